#!/usr/bin/python3
"""End-to-end tests of lsm-runner: exit codes, messages, outputs, determinism.

    /usr/bin/python3 tests/cli/test_cli.py RUNNER SOURCE_DIR
"""
import glob
import json
import os
import shutil
import subprocess
import sys
import tempfile
import unittest

RUNNER = None
SRC = None
SMALL = ["--set", "geometry.nx=16", "--set", "geometry.block_rows=6", "--set", "time.duration=300",
         "--set", "loading.plate_speed_vp=0.003", "--set", "time.policy=fixed", "--set", "time.dt=0.1"]


def run(*args, cwd=None):
    p = subprocess.run([RUNNER, *args], capture_output=True, text=True, cwd=cwd, timeout=600)
    return p.returncode, p.stdout, p.stderr


class Cli(unittest.TestCase):
    def setUp(self):
        self.tmp = tempfile.mkdtemp(prefix="lsm-cli-")
        self.scenario = os.path.join(SRC, "scenarios", "flat_fault.yaml")

    def tearDown(self):
        shutil.rmtree(self.tmp, ignore_errors=True)

    def test_help_lists_options_and_exit_codes(self):
        rc, out, _ = run("--help")
        self.assertEqual(rc, 0)
        for word in ("--out", "--set", "--threads", "--quiet", "Exit codes"):
            self.assertIn(word, out)

    def test_small_run_writes_a_valid_summary(self):
        import jsonschema
        out = os.path.join(self.tmp, "a")
        rc, _, err = run(self.scenario, "--out", out, "--quiet", *SMALL)
        self.assertEqual(rc, 0, err)
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        with open(os.path.join(SRC, "schemas", "summary.schema.json")) as f:
            jsonschema.validate(s, json.load(f))
        # The public contract of issue 2 and 3.
        for path in ("scenario.name", "scenario.sha256", "model.normal_force", "run.steps",
                     "run.model_time", "run.wall_seconds", "run.particle_steps_per_second",
                     "energy.max_error", "mu_f.mean", "mu_f.min", "mu_f.max", "bonds.broken",
                     "state_digest", "heat.E_h", "heat.E_th", "heat.eps_h", "heat.mu_h",
                     "friction.method", "friction.unconverged_solves", "friction.max_slip_residual"):
            node = s
            for k in path.split("."):
                self.assertIn(k, node, path)
                node = node[k]
        self.assertEqual(s["run"]["steps"], 3000)  # 300 / 0.1, not one more from round-off
        # Eq. 92 echoed: 300 MPa -> 0.004811 (docs/MODEL.md, "Units and interactions" check value).
        self.assertAlmostEqual(s["model"]["normal_force"], 0.004811, places=6)
        # ... and to round-off: with rho = 3000 kg/m^3 and Vp = 3 sqrt 3 km/s, Eq. 92 is
        # F_n = sigma[MPa] sqrt 3 / 108000 exactly; ~10 roundings of 2^-53 each in the code,
        # 3 here, and Vp's own: within 16 u = 1.8e-15 (the summary keeps every digit).
        import math
        self.assertLess(abs(s["model"]["normal_force"] / (300 * math.sqrt(3) / 108000) - 1), 1.8e-15)
        self.assertTrue(os.path.getsize(os.path.join(out, "timeseries.csv")) > 0)

    def test_summary_of_a_schedule_starting_in_reverse_is_valid(self):
        # A first segment with plate_speed_vp < 0 (allowed) gave model.plate_speed < 0, which
        # the summary schema refused (minimum 0).
        import jsonschema
        out = os.path.join(self.tmp, "reverse")
        rc, _, err = run(self.scenario, "--out", out, "--quiet", "--set", "geometry.nx=16",
                         "--set", "geometry.block_rows=6", "--set", "time.duration=20",
                         "--set", "loading.schedule=[{duration: 10, plate_speed_vp: -0.003}]")
        self.assertEqual(rc, 0, err)
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertLess(s["model"]["plate_speed"], 0)
        with open(os.path.join(SRC, "schemas", "summary.schema.json")) as f:
            jsonschema.validate(s, json.load(f))

    def test_snapshots_open_as_xdmf_with_h5_data(self):
        import h5py
        import xml.etree.ElementTree as ET
        out = os.path.join(self.tmp, "snap")
        rc, _, err = run(self.scenario, "--out", out, "--quiet", *SMALL, "--set", "output.snapshot_interval=100")
        self.assertEqual(rc, 0, err)
        root = ET.parse(os.path.join(out, "snapshots.xdmf")).getroot()
        grids = root.findall("./Domain/Grid/Grid")
        times = [float(g.find("Time").get("Value")) for g in grids]
        self.assertEqual(len(times), 4)
        for got, want in zip(times, (0.0, 100.0, 200.0, 300.0)):
            self.assertAlmostEqual(got, want, delta=1e-9)  # model time is a sum of 0.1 steps
        for g in grids:
            for item in g.iter("DataItem"):
                path, ds = item.text.split(":")
                with h5py.File(os.path.join(out, path)) as f:
                    dims = tuple(int(d) for d in item.get("Dimensions").split())
                    self.assertEqual(f[ds].shape, dims)

    def test_same_scenario_same_bits_any_thread_count(self):
        for policy in ("fixed", "adaptive"):
            digests = []
            for k, threads in enumerate(("1", "1", "2")):
                out = os.path.join(self.tmp, f"d{policy}{k}")
                rc, _, err = run(self.scenario, "--out", out, "--quiet", "--threads", threads, *SMALL,
                                 "--set", f"time.policy={policy}")
                self.assertEqual(rc, 0, err)
                with open(os.path.join(out, "summary.json")) as f:
                    digests.append(json.load(f)["state_digest"])
            self.assertEqual(len(set(digests)), 1, (policy, digests))

    def test_every_loop_on_the_threads_gives_the_same_bits(self):
        # Thresholds of 1 put every loop, friction pass and contact search that has a parallel
        # form on the threads, the gouge's friction solve included (the tuner off): the digest
        # must equal the one-thread run's (docs/PERFORMANCE.md, "Threads"), and a threshold of
        # 0 is refused.
        gouge = os.path.join(SRC, "scenarios", "gouge.yaml")
        small = ["--set", "geometry.nx=32", "--set", "geometry.block_rows=12", "--set",
                 "geometry.gouge.rows=8", "--set", "time.duration=200", "--set",
                 "output.snapshot_interval=0", "--set", "checkpoint.every_model_time=0"]
        digests = []
        for threads in ("1", "2"):
            out = os.path.join(self.tmp, f"t{threads}")
            rc, _, err = run(gouge, "--out", out, "--quiet", "--threads", threads,
                             "--parallel-min-items", "1", "--parallel-min-pairs", "1",
                             "--no-thread-tuning", *small)
            self.assertEqual(rc, 0, err)
            with open(os.path.join(out, "summary.json")) as f:
                summary = json.load(f)
            self.assertGreater(summary["friction"]["pair_solves"], 0)  # the solve really ran
            self.assertFalse(summary["process"]["thread_tuning"]["enabled"])
            self.assertEqual(summary["process"]["thread_tuning"]["steps_on_threads"],
                             summary["run"]["steps"])
            digests.append(summary["state_digest"])
        self.assertEqual(digests[0], digests[1])
        # With the tuner (runner/thread_tuner.hpp) the run switches between every loop on the
        # threads and every loop on one thread in its trials (32 steps of warm-up, then slices
        # of 32 steps; a trial whose first round is decisive ends after it, and the next one
        # starts 500 steps later): the same bits again.
        out = os.path.join(self.tmp, "tuned")
        rc, _, err = run(gouge, "--out", out, "--quiet", "--threads", "2",
                         "--parallel-min-items", "1", "--parallel-min-pairs", "1", *small)
        self.assertEqual(rc, 0, err)
        with open(os.path.join(out, "summary.json")) as f:
            summary = json.load(f)
        tuning = summary["process"]["thread_tuning"]
        self.assertTrue(tuning["enabled"])
        self.assertGreaterEqual(tuning["trials"], 1)
        self.assertGreaterEqual(tuning["steps_on_one_thread"], 32)
        self.assertEqual(tuning["steps_on_threads"] + tuning["steps_on_one_thread"],
                         summary["run"]["steps"])
        self.assertEqual(summary["state_digest"], digests[0])
        rc, _, err = run(gouge, "--out", os.path.join(self.tmp, "t0"), "--parallel-min-pairs", "0")
        self.assertEqual(rc, 2, err)
        self.assertFalse(os.path.exists(os.path.join(self.tmp, "t0")))

    def test_bad_scenarios_exit_2_with_location_and_write_nothing(self):
        files = sorted(glob.glob(os.path.join(SRC, "tests", "data", "bad_scenarios", "*.yaml")))
        self.assertGreaterEqual(len(files), 25)
        for path in files:
            out = os.path.join(self.tmp, "bad")
            rc, _, err = run(path, "--out", out, "--quiet")
            with self.subTest(path=os.path.basename(path)):
                self.assertEqual(rc, 2, err)
                self.assertIn(os.path.basename(path) + ":", err)
                self.assertFalse(os.path.exists(os.path.join(out, "summary.json")))

    def test_every_error_of_a_scenario_is_printed(self):
        # tests/data/bad_scenarios/three_errors.yaml holds three errors (two the schema finds,
        # one the semantic checks find): one line each, in the file's order, exit 2.
        path = os.path.join(SRC, "tests", "data", "bad_scenarios", "three_errors.yaml")
        rc, _, err = run(path, "--out", os.path.join(self.tmp, "three"), "--quiet")
        self.assertEqual(rc, 2, err)
        lines = [l for l in err.splitlines() if l.startswith("lsm-runner: error: ")]
        self.assertEqual(len(lines), 3, err)
        for line, where in zip(lines, (":9:3: material.mux: ", ":11:16: loading.sigma_n_mpa: ",
                                       ":13:7: time.dt: ")):
            self.assertIn("three_errors.yaml" + where, line)

    def test_parser_hangs_found_by_the_fuzzer_are_refused_promptly(self):
        # yaml-cpp 0.7's LoadAll never returns on a stray ',' outside a flow collection (the
        # fuzzer found these); the loader walks the documents itself and refuses them with the
        # position of the ','. 30 s is ten times a normal refusal on a loaded CI machine.
        import time
        files = sorted(glob.glob(os.path.join(SRC, "tests", "data", "fuzz_regressions", "*comma*")))
        self.assertGreaterEqual(len(files), 2)
        for path in files:
            t0 = time.time()
            rc, _, err = run(path, "--out", os.path.join(self.tmp, "hang"), "--quiet")
            with self.subTest(path=os.path.basename(path)):
                self.assertEqual(rc, 2, err)
                self.assertIn("unexpected ',' outside any [ ] or { }", err)
                self.assertLess(time.time() - t0, 30)

    def test_missing_file_and_directory(self):
        rc, _, err = run(os.path.join(self.tmp, "nope.yaml"))
        self.assertEqual(rc, 2)
        self.assertIn("nope.yaml:0:0:", err)
        rc, _, err = run(self.tmp)
        self.assertEqual(rc, 2)

    def test_bad_override_names_set_location_and_key(self):
        rc, _, err = run(self.scenario, "--out", os.path.join(self.tmp, "o"), "--set", "material.mu=abc")
        self.assertEqual(rc, 2)
        self.assertIn("--set material.mu=abc:1:13: material.mu:", err)
        rc, _, err = run(self.scenario, "--set", "material.mux=1")
        self.assertEqual(rc, 2)
        self.assertIn("did you mean 'mu'", err)

    def test_bad_command_line_is_exit_2(self):
        rc, _, _ = run(self.scenario, "--threads", "0")
        self.assertEqual(rc, 2)
        rc, _, _ = run(self.scenario, "--no-such-option")
        self.assertEqual(rc, 2)
        rc, _, _ = run()
        self.assertEqual(rc, 2)

    def test_output_path_is_a_file_is_exit_4(self):
        blocker = os.path.join(self.tmp, "file")
        with open(blocker, "w") as f:
            f.write("x")
        rc, _, err = run(self.scenario, "--out", blocker, "--quiet", *SMALL)
        self.assertEqual(rc, 4, err)

    def test_end_of_run_warnings_say_what_the_figures_cannot_mean(self):
        # SMALL at 100 time units ends with one slip event: mu_h is not over whole cycles
        # (Eq. 97). At 400 it has ten events, some 2-3 time units long: a sample every 10 does
        # not resolve them; every step does (sample_interval 0.05, below the step: every
        # step), and mu_h is over whole cycles then.
        def warnings(out, *sets):
            rc, _, err = run(self.scenario, "--quiet", *SMALL, "--out", out, *sets)
            self.assertEqual(rc, 0, err)
            with open(os.path.join(out, "summary.json")) as f:
                return json.load(f).get("warnings", [])
        w = warnings(os.path.join(self.tmp, "w1"), "--set", "time.duration=100")
        self.assertTrue(any(x.startswith("heat.mu_h is not over whole slip cycles") for x in w), w)
        fast = ["--set", "time.duration=400"]
        w = warnings(os.path.join(self.tmp, "w2"), *fast)
        self.assertTrue(any(x.startswith("output.sample_interval = 10 is longer") for x in w), w)
        self.assertFalse(any(x.startswith("heat.mu_h") for x in w), w)
        w = warnings(os.path.join(self.tmp, "w3"), *fast, "--set", "output.sample_interval=0.05")
        self.assertEqual(w, [])

    def test_cundall_dt_bound_warns_or_refuses(self):
        args = [self.scenario, "--quiet", *SMALL, "--set", "friction.method=cundall",
                "--set", "friction.cundall.ks=100"]
        out = os.path.join(self.tmp, "c")
        rc, _, err = run(*args, "--out", out)
        self.assertEqual(rc, 0, err)
        with open(os.path.join(out, "summary.json")) as f:
            s = json.load(f)
        self.assertTrue(any("Eq. 38" in w for w in s.get("warnings", [])))
        rc, _, err = run(*args, "--out", os.path.join(self.tmp, "c2"), "--set", "friction.cundall.enforce_dt_bound=true")
        self.assertEqual(rc, 2)
        self.assertIn("time.dt", err)


class SeriesColumns(unittest.TestCase):
    def test_lsmio_columns_are_the_runners(self):
        # One column table in the runner (runner/series.cpp); analysis/lsmio.py lists the same
        # columns in the same order, and this holds them together.
        sys.path.insert(0, os.path.join(SRC, "analysis"))
        import lsmio
        out = tempfile.mkdtemp(prefix="lsm-columns-")
        try:
            rc, _, err = run(os.path.join(SRC, "tests", "data", "hostile", "tiny.yaml"), "--out",
                             out, "--quiet", "--set", "time.duration=10")
            self.assertEqual(rc, 0, err)
            with open(os.path.join(out, "timeseries.csv")) as f:
                header = f.readline().strip().split(",")
            self.assertEqual(tuple(header), tuple(lsmio.COLUMNS))
        finally:
            shutil.rmtree(out, ignore_errors=True)


class UsersLookFor(unittest.TestCase):
    def test_version_check_and_slurm_options(self):
        tiny = os.path.join(SRC, "tests", "data", "hostile", "tiny.yaml")
        rc, out, _ = run("--version")
        self.assertEqual(rc, 0)
        self.assertRegex(out, r"^lsm-runner \d+\.\d+\.\d+")
        # --check: the resolved scenario on stdout, what would be built on stderr, nothing written.
        cwd = tempfile.mkdtemp(prefix="lsm-check-")
        try:
            rc, out, err = run("--check", tiny, cwd=cwd)
            self.assertEqual(rc, 0, err)
            self.assertEqual(json.loads(out)["geometry"]["nx"], 16)
            self.assertIn("is valid: 256 particles", err)
            self.assertIn("step limit 2/omega_max", err)
            # A scenario that leaves friction.method out is told that it runs frictionless.
            self.assertIn("friction.method is not set", err)
            self.assertEqual(os.listdir(cwd), [])
            rc, _, err = run("--check", tiny, "--set", "time.dt=0.9", cwd=cwd)
            self.assertEqual(rc, 2, err)
            # --slurm-option lines, and a value that could carry anything else is refused.
            job = os.path.join(cwd, "job.sh")
            rc, _, err = run(tiny, "--out", os.path.join(cwd, "o"), "--emit-slurm", job,
                             "--slurm-option", "time=04:00:00", "--slurm-option", "partition=long")
            self.assertEqual(rc, 0, err)
            with open(job) as f:
                text = f.read()
            self.assertIn("#SBATCH --time=04:00:00\n", text)
            self.assertIn("#SBATCH --partition=long\n", text)
            # The thread options reach every case's lsm-runner (runner/sweep.cpp).
            rc, _, err = run(tiny, "--out", os.path.join(cwd, "o"), "--emit-slurm", job,
                             "--threads", "2", "--parallel-min-pairs", "4096",
                             "--no-thread-tuning")
            self.assertEqual(rc, 0, err)
            with open(job) as f:
                srun = [line for line in f if line.startswith("srun ")]
            self.assertEqual(len(srun), 1, srun)
            self.assertIn(" --threads 2 --parallel-min-items 8192 --parallel-min-pairs 4096 "
                          "--no-thread-tuning", srun[0])
            rc, _, err = run(tiny, "--emit-slurm", job, "--slurm-option", "time=1\nsrun evil")
            self.assertEqual(rc, 2, err)
            rc, _, err = run(tiny, "--emit-slurm", job, "--slurm-option", "output=/etc/x")
            self.assertEqual(rc, 2, err)
            # Given with its dashes it was written "#SBATCH ----time=1".
            rc, _, err = run(tiny, "--emit-slurm", job, "--slurm-option", "--time=1")
            self.assertEqual(rc, 2, err)
            self.assertIn("without the leading dashes", err)
            # An empty --out (an unset shell variable) is refused, not taken as the default.
            rc, _, err = run(tiny, "--out", "", "--check")
            self.assertEqual(rc, 2, err)
            self.assertIn("--out: an empty directory name", err)
        finally:
            shutil.rmtree(cwd, ignore_errors=True)


class Snapshots(unittest.TestCase):
    def test_every_contact_is_in_the_snapshot_beside_the_drawn_ones(self):
        # The drawing leaves out the pairs across the periodic seam; /contacts holds them all
        # (fault_heat.py --snapshots summed the drawn ones and came out ~1 pair in 2 nx low).
        import h5py
        import numpy as np
        out = tempfile.mkdtemp(prefix="lsm-contacts-")
        try:
            rc, _, err = run(os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out,
                             "--quiet", "--set", "geometry.nx=16", "--set", "geometry.block_rows=6",
                             "--set", "time.duration=30", "--set", "output.snapshot_interval=10",
                             "--set", "output.sample_interval=10")
            self.assertEqual(rc, 0, err)
            series = {}
            with open(os.path.join(out, "timeseries.csv")) as f:
                head = f.readline().strip().split(",")
                for line in f:
                    row = dict(zip(head, line.strip().split(",")))
                    series[round(float(row["t"]))] = int(float(row["contacts"]))
            seam = 0
            for path in sorted(glob.glob(os.path.join(out, "snapshots", "snap_0*.h5"))):
                with h5py.File(path) as h:
                    t = round(float(h.attrs["time"]))
                    pairs = h["contacts/pairs"][()]
                    self.assertEqual(len(pairs), series[t], path)
                    for name in ("normal_force", "friction_force", "friction_limit", "state"):
                        self.assertEqual(len(h["contacts/" + name]), len(pairs), name)
                    drawn = {tuple(p) for p in h["contact_cells"][()]}
                    self.assertLessEqual(drawn, {tuple(p) for p in pairs})
                    x = h["positions"][:, 0]
                    seam += int(np.sum(np.abs(x[pairs[:, 0]] - x[pairs[:, 1]]) > 8))
                    self.assertEqual(len(pairs) - len(drawn),
                                     int(np.sum(np.abs(x[pairs[:, 0]] - x[pairs[:, 1]]) > 8)))
            self.assertGreater(seam, 0, "the test wants pairs across the seam")
        finally:
            shutil.rmtree(out, ignore_errors=True)

    def test_meshio_reads_every_snapshot_with_its_cells_and_fields(self):
        # ParaView's Xdmf3 reader and meshio build cells from the topology: without explicit
        # connectivity they showed 0 cells. meshio (Debian python3-meshio) reads the index back.
        try:
            import meshio
        except ImportError:
            self.skipTest("python3-meshio is not installed (tools/install-deps.sh installs it)")
        out = tempfile.mkdtemp(prefix="lsm-snapshots-")
        try:
            rc, _, err = run(os.path.join(SRC, "tests", "data", "hostile", "tiny.yaml"), "--out",
                             out, "--quiet", "--set", "output.snapshot_interval=100")
            self.assertEqual(rc, 0, err)
            with meshio.xdmf.TimeSeriesReader(os.path.join(out, "snapshots.xdmf")) as r:
                points, cells = r.read_points_cells()
                self.assertEqual(points.shape, (256, 3))  # 16 x 2 x 8 particles
                self.assertEqual([c.type for c in cells], ["vertex"])
                self.assertEqual(len(cells[0].data), 256)
                self.assertEqual(r.num_steps, 3)  # t = 0, 100, 200
                for k in range(r.num_steps):
                    _, fields, _ = r.read_data(k)
                    for name in ("velocity", "speed", "radius", "heat", "kind", "broken_bonds",
                                 "region", "grain"):
                        self.assertIn(name, fields)
                    self.assertTrue((fields["radius"] == 0.5).all())  # r0 / 2
            # The bonds of the same snapshots, as line cells over the same points.
            with meshio.xdmf.TimeSeriesReader(os.path.join(out, "snapshot_bonds.xdmf")) as r:
                points, cells = r.read_points_cells()
                self.assertEqual(points.shape, (256, 3))
                self.assertEqual([c.type for c in cells], ["line"])
                lines = cells[0].data
                self.assertTrue(len(lines) > 0)
                _, _, cell_fields = r.read_data(0)
                self.assertEqual(len(cell_fields["broken"][0]), len(lines))
                # Every drawn bond is short: none crosses the periodic boundary.
                d = points[lines[:, 0]] - points[lines[:, 1]]
                self.assertTrue(((d ** 2).sum(axis=1) < 1.2 ** 2).all())
            # The final state is always a snapshot, also between multiples of the interval.
            rc, _, err = run(os.path.join(SRC, "tests", "data", "hostile", "tiny.yaml"), "--out",
                             out, "--quiet", "--resume", "--set", "output.snapshot_interval=100",
                             "--set", "time.duration=250")
            self.assertEqual(rc, 0, err)
            with meshio.xdmf.TimeSeriesReader(os.path.join(out, "snapshots.xdmf")) as r:
                r.read_points_cells()
                times = [r.read_data(k)[0] for k in range(r.num_steps)]
            self.assertEqual(len(times), 4)
            self.assertEqual(times, sorted(times))
            self.assertAlmostEqual(times[-1], 250, delta=0.05)
        finally:
            shutil.rmtree(out, ignore_errors=True)

    def test_meshio_reads_the_contacts_with_their_forces(self):
        # Touching unbonded pairs as line cells (snapshot_contacts.xdmf), the cells of each
        # snapshot its own. meshio's TimeSeriesReader reads one mesh, so each step's grid is
        # pointed at in turn (the reader's mesh_grid) and read by meshio's own parser.
        try:
            import meshio
            import numpy as np
        except ImportError:
            self.skipTest("python3-meshio is not installed (tools/install-deps.sh installs it)")
        out = tempfile.mkdtemp(prefix="lsm-contacts-")
        mu = 0.8
        try:
            # The flat fault at 300 MPa, lsm friction: the faces interlock under the load within
            # the P-wave crossing time of 16 rows (~15 time units), so later snapshots have
            # contacts, some stuck, and with the shear some sliding.
            rc, _, err = run(os.path.join(SRC, "scenarios", "flat_fault.yaml"), "--out", out,
                             "--quiet", "--set", "geometry.nx=16", "--set", "geometry.block_rows=8",
                             "--set", "time.duration=300", "--set", "output.snapshot_interval=100",
                             "--set", f"material.mu={mu}")
            self.assertEqual(rc, 0, err)
            with meshio.xdmf.TimeSeriesReader(os.path.join(out, "snapshot_contacts.xdmf")) as r:
                self.assertEqual(r.num_steps, 4)  # t = 0, 100, 200, 300
                collection = list(r.collection)
                seen_states = set()
                for k in range(1, r.num_steps):
                    r.mesh_grid = collection[k]
                    points, cells = r.read_points_cells()
                    _, _, cd = r.read_data(k)
                    self.assertEqual([c.type for c in cells], ["line"])
                    lines = cells[0].data
                    self.assertGreater(len(lines), 0)
                    normal = cd["normal_force"][0]
                    friction = cd["friction_force"][0]
                    limit = cd["friction_limit"][0]
                    state = cd["state"][0]
                    for a in (normal, friction, limit, state):
                        self.assertEqual(len(a), len(lines))
                    # Repulsion of an unbonded pair k (r0 - r) for r < r0 (Eq. 6; k = r0 = 1),
                    # r from the snapshot's own positions: equal to rounding (1e-12).
                    r_ij = np.sqrt(((points[lines[:, 0]] - points[lines[:, 1]]) ** 2).sum(axis=1))
                    self.assertTrue((r_ij < 1.0).all())
                    self.assertTrue(np.allclose(normal, 1.0 - r_ij, rtol=0, atol=1e-12))
                    # Coulomb limit M a_d = mu k (r0 - r) (Eq. 10), to rounding.
                    self.assertTrue(np.allclose(limit, mu * normal, rtol=1e-12, atol=0))
                    # Friction never exceeds the limit; a sliding pair (dynamic 0, starting 3)
                    # sits on it (the lsm solve's bound, docs/MODEL.md, "Friction").
                    self.assertTrue((np.abs(friction) <= limit * (1 + 1e-12)).all())
                    sliding = (state == 0) | (state == 3)
                    self.assertTrue(np.allclose(np.abs(friction[sliding]), limit[sliding],
                                                rtol=1e-12, atol=0))
                    self.assertTrue(set(state.tolist()) <= {0, 1, 2, 3, 4})
                    seen_states |= set(state.tolist())
                # Stuck pairs (static 1) and sliding ones both occur in these 300 time units.
                self.assertIn(1, seen_states)
                self.assertTrue(seen_states & {0, 3})
        finally:
            shutil.rmtree(out, ignore_errors=True)


if __name__ == "__main__":
    RUNNER, SRC = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    unittest.main(argv=[sys.argv[0], "-v"])
