#!/usr/bin/python3
"""End to end on a real scheduler: the job-array script of `lsm-runner --emit-slurm` runs as
written with `sbatch` on a private single-node Slurm cluster that this test starts itself
(munged, slurmctld -D and slurmd -D, all in a temporary directory, SLURM_CONF pointing there).
Every case writes a valid summary.json, each array task its own Slurm output file, and
analysis/sweep_plots.py reads the sweep's index.

    /usr/bin/python3 tests/cli/test_slurm.py RUNNER SOURCE_DIR      (or: cd build && ctest -L slurm)

The daemons run as the user running the test (root or not; SlurmUser is that user). Needs
Debian's slurm-wlm and munge (apt-get install slurm-wlm munge); where slurmctld, slurmd,
sbatch or munged is missing it prints why and exits 77, which CTest reports as skipped.
"""
import json
import pwd
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

SKIP = 77  # CTest SKIP_RETURN_CODE
# Three cases of the small flat fault of test_sweep.py, 300 model time units each (a few
# seconds of one core apiece).
SCENARIO = """name: slurm_sweep
geometry: {nx: 32, block_rows: 16}
loading: {plate_speed_vp: 0.003}
friction: {method: lsm}
time: {policy: fixed, dt: 0.1, duration: 300}
checkpoint: {every_model_time: 100}
sweep:
  mode: cartesian
  over:
    - key: material.mu
      values: [0.3, 0.45, 0.6]
"""
MUS = [0.3, 0.45, 0.6]
JOB_TIMEOUT = 900  # s for the whole array on a loaded 2-core machine


def tool(name):
    return shutil.which(name, path=os.environ.get("PATH", "") + ":/usr/sbin:/sbin")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Cluster:
    """munged + slurmctld + slurmd of one node named localhost, private to a directory."""

    def __init__(self, root, tools):
        self.root, self.tools, self.procs = root, tools, []
        # Nothing of an outer Slurm job (if the test runs inside one) leaks into this cluster.
        self.env = {k: v for k, v in os.environ.items() if not k.startswith(("SLURM_", "SBATCH_"))}
        self.env["SLURM_CONF"] = os.path.join(root, "slurm.conf")
        for d in ("munge", "state", "spool", "log"):
            os.makedirs(os.path.join(root, d), mode=0o700, exist_ok=True)
        self.sock = os.path.join(root, "munge", "munge.socket")

    def log(self, name):
        try:
            with open(os.path.join(self.root, "log", name), errors="replace") as f:
                return f.read()[-3000:]
        except OSError:
            return "(no log)"

    def logs(self):
        return "\n".join(f"--- {n} ---\n{self.log(n)}"
                         for n in ("munged.log", "slurmctld.log", "slurmd.log"))

    def write_config(self):
        key = os.path.join(self.root, "munge", "munge.key")
        with open(key, "wb") as f:
            f.write(os.urandom(1024))
        os.chmod(key, 0o400)
        user = pwd.getpwuid(os.getuid()).pw_name
        r = self.root
        conf = f"""ClusterName=lsmtest
SlurmctldHost=localhost(127.0.0.1)
SlurmUser={user}
SlurmdUser={user}
SlurmctldPort={free_port()}
SlurmdPort={free_port()}
AuthType=auth/munge
CredType=cred/munge
AuthInfo=socket={self.sock}
StateSaveLocation={r}/state
SlurmdSpoolDir={r}/spool
SlurmctldPidFile={r}/slurmctld.pid
SlurmdPidFile={r}/slurmd.pid
SlurmctldLogFile={r}/log/slurmctld.log
SlurmdLogFile={r}/log/slurmd.log
SlurmctldDebug=info
SlurmdDebug=info
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
JobCompType=jobcomp/none
MpiDefault=none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
SchedulerType=sched/backfill
NodeName=localhost NodeAddr=127.0.0.1 CPUs={os.cpu_count() or 1} State=UNKNOWN
PartitionName=debug Nodes=localhost Default=YES MaxTime=INFINITE State=UP
"""
        with open(self.env["SLURM_CONF"], "w") as f:
            f.write(conf)

    def start(self, name, args):
        p = subprocess.Popen(args, cwd=self.root, env=self.env, stdout=subprocess.DEVNULL,
                             stderr=open(os.path.join(self.root, "log", name + ".err"), "w"),
                             start_new_session=True)
        self.procs.append(p)
        return p

    def up(self):
        self.write_config()
        r = self.root
        self.start("munged", [self.tools["munged"], "-F", "-f", "--socket", self.sock,
                              "--key-file", os.path.join(r, "munge", "munge.key"),
                              "--pid-file", os.path.join(r, "munge", "munged.pid"),
                              "--seed-file", os.path.join(r, "munge", "munged.seed"),
                              "--log-file", os.path.join(r, "log", "munged.log")])
        self.wait(lambda: os.path.exists(self.sock), 20, "munged's socket")
        self.start("slurmctld", [self.tools["slurmctld"], "-D", "-c", "-i"])
        self.start("slurmd", [self.tools["slurmd"], "-D", "-N", "localhost"])

        def idle():
            p = subprocess.run([self.tools["sinfo"], "-h", "-n", "localhost", "-o", "%t"],
                               env=self.env, capture_output=True, text=True)
            return p.returncode == 0 and p.stdout.strip() == "idle"
        self.wait(idle, 120, "the node idle in sinfo")

    def wait(self, ok, seconds, what):
        t0 = time.time()
        while not ok():
            for p in self.procs:
                if p.poll() is not None:
                    raise RuntimeError(f"{p.args[0]} exited ({p.returncode}) while waiting for "
                                       f"{what}\n{self.logs()}")
            if time.time() - t0 > seconds:
                raise RuntimeError(f"no {what} after {seconds} s\n{self.logs()}")
            time.sleep(0.5)

    def down(self):
        # The daemons in the reverse order they started; each in its own session (no
        # children of theirs are left behind).
        for p in reversed(self.procs):
            if p.poll() is None:
                try:
                    os.killpg(p.pid, signal.SIGTERM)
                except ProcessLookupError:
                    pass
        for p in reversed(self.procs):
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()


def check(cond, msg):
    if not cond:
        raise AssertionError(msg)


def main():
    runner, src = os.path.abspath(sys.argv[1]), os.path.abspath(sys.argv[2])
    tools = {n: tool(n) for n in ("munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo",
                                 "scontrol")}
    missing = [n for n, p in tools.items() if p is None]
    if missing:
        print(f"test_slurm: SKIPPED: {', '.join(missing)} not found "
              "(Debian: apt-get install slurm-wlm munge)")
        return SKIP
    t_start = time.time()
    tmp = tempfile.mkdtemp(prefix="lsm-slurm-")
    cluster = Cluster(os.path.join(tmp, "cluster"), tools)
    try:
        cluster.up()
        t_up = time.time()
        print(f"test_slurm: cluster up in {t_up - t_start:.1f} s", flush=True)
        scenario = os.path.join(tmp, "slurm_sweep.yaml")
        with open(scenario, "w") as f:
            f.write(SCENARIO)
        # A fresh --out that does not exist yet: the script must run as written.
        out, job = os.path.join(tmp, "sweep", "out"), os.path.join(tmp, "job.sh")
        p = subprocess.run([runner, scenario, "--out", out, "--emit-slurm", job, "--threads", "1",
                            "--slurm-option", "time=00:30:00", "--slurm-option", "partition=debug"],
                           capture_output=True, text=True)
        check(p.returncode == 0, f"--emit-slurm failed: {p.stderr}")
        # Submitted from another directory, as a user would: nothing may depend on the cwd.
        def submit_and_wait():
            p = subprocess.run([tools["sbatch"], "--parsable", job], cwd=tmp, env=cluster.env,
                               capture_output=True, text=True)
            check(p.returncode == 0, f"sbatch failed: {p.stderr}\n{cluster.logs()}")
            jobid = p.stdout.strip().split(";")[0]
            print(f"test_slurm: submitted job {jobid}", flush=True)

            def job_gone():
                q = subprocess.run([tools["squeue"], "-h", "-j", jobid, "-o", "%i %t"],
                                   env=cluster.env, capture_output=True, text=True)
                # Gone once no task is pending or running: squeue prints nothing, or refuses a
                # job id the controller has already forgotten (any other error: ask again).
                return (q.returncode == 0 and q.stdout.strip() == "") or "Invalid job id" in q.stderr
            cluster.wait(job_gone, JOB_TIMEOUT, f"end of job {jobid}")
            # Each array task ended COMPLETED with exit code 0 (the controller keeps finished
            # jobs for MinJobAge, 300 s by default).
            q = subprocess.run([tools["scontrol"], "-o", "show", "job", jobid], env=cluster.env,
                               capture_output=True, text=True)
            states = sorted(
                (int(f["ArrayTaskId"]), f["JobState"], f["ExitCode"])
                for f in (dict(w.split("=", 1) for w in line.split() if "=" in w)
                          for line in q.stdout.splitlines()))
            want = [(k, "COMPLETED", "0:0") for k in range(len(MUS))]
            check(states == want, f"array tasks of {jobid}: {states}, expected {want}\n"
                  f"{q.stderr}{cluster.logs()}")
            return jobid
        jobid = submit_and_wait()
        t_done = time.time()
        print(f"test_slurm: array finished in {t_done - t_up:.1f} s", flush=True)

        # Every array task wrote its Slurm output file where the script said, and ran its case.
        for k, mu in enumerate(MUS):
            log = os.path.join(out, f"slurm-{jobid}_{k}.out")
            check(os.path.exists(log), f"no {log}: {os.listdir(out)}\n{cluster.logs()}")
            summary = os.path.join(out, f"case_{k:03d}", "summary.json")
            with open(log, errors="replace") as f:
                text = f.read()
            check(os.path.exists(summary), f"no {summary}; task output:\n{text}\n{cluster.logs()}")
            with open(summary) as f:
                s = json.load(f)
            check(s["model"]["mu"] == mu, f"case_{k:03d}: mu {s['model']['mu']} != {mu}")
            check(s["sweep_case"]["name"] == f"case_{k:03d}", s["sweep_case"])
            check(s["run"]["status"] == "completed", s["run"])
            # 3000 fixed steps of dt 0.1 reach the scenario's duration (to rounding).
            check(abs(s["run"]["model_time"] - 300) < 1e-6 * 300, s["run"])
        # The summaries are valid against the schema.
        try:
            import jsonschema
            with open(os.path.join(src, "schemas", "summary.schema.json")) as f:
                schema = json.load(f)
            for k in range(len(MUS)):
                with open(os.path.join(out, f"case_{k:03d}", "summary.json")) as f:
                    jsonschema.validate(json.load(f), schema)
        except ImportError:
            print("test_slurm: python3-jsonschema absent: summaries not validated")
        # The index names every case, and the sweep plots read it.
        with open(os.path.join(out, "sweep_index.json")) as f:
            idx = json.load(f)
        check([c["name"] for c in idx["cases"]] == [f"case_{k:03d}" for k in range(len(MUS))], idx)
        check([c["values"]["material.mu"] for c in idx["cases"]] == MUS, idx)
        p = subprocess.run(["/usr/bin/python3", os.path.join(src, "analysis", "sweep_plots.py"), out],
                           capture_output=True, text=True)
        check(p.returncode == 0, f"sweep_plots.py failed: {p.stderr}")
        with open(os.path.join(out, "plots", "sweep_table.csv")) as f:
            rows = f.read().splitlines()
        check(len(rows) == 1 + len(MUS), rows)  # header and one row per case
        check(os.path.exists(os.path.join(out, "plots", "material.mu.png")), os.listdir(out))
        # Submitting the same script again (what a requeue or a user's re-run does) leaves the
        # finished cases as they are: each task recognises its completed summary.
        digests = {}
        for k in range(len(MUS)):
            p = os.path.join(out, f"case_{k:03d}", "summary.json")
            with open(p) as f:
                digests[k] = (os.stat(p).st_mtime_ns, json.load(f)["state_digest"])
        again = submit_and_wait()
        for k in range(len(MUS)):
            log = os.path.join(out, f"slurm-{again}_{k}.out")
            check(os.path.exists(log), f"no {log} after the second submission")
            p = os.path.join(out, f"case_{k:03d}", "summary.json")
            with open(p) as f:
                now = (os.stat(p).st_mtime_ns, json.load(f)["state_digest"])
            check(now == digests[k], f"case_{k:03d} was run again: {digests[k]} -> {now}")
        print(f"test_slurm: OK ({len(MUS)} array tasks; total {time.time() - t_start:.1f} s)")
        return 0
    except (AssertionError, RuntimeError, KeyError, ValueError) as e:
        print(f"test_slurm: FAILED: {e}", file=sys.stderr)
        return 1
    finally:
        cluster.down()
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
