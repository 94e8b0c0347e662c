#!/usr/bin/python3
"""bench/region_balance.py and its preloaded library (bench/region_balance.cpp): a run on two
threads with every loop on the threads reports each region's calls, wall time and per-thread
work consistently, and the bond pass among them.

    /usr/bin/python3 tests/cli/test_region_balance.py BUILD_DIR SOURCE_DIR
"""
import os
import shutil
import sys
import unittest

BUILD = SRC = None


class RegionBalance(unittest.TestCase):
    @classmethod
    def setUpClass(cls):
        sys.path.insert(0, os.path.join(SRC, "bench"))
        import region_balance
        # 32 x 32, 50 units: ~250 steps; thresholds of 1 put every loop on the two threads
        cls.report = region_balance.measure(
            BUILD, os.path.join(BUILD, "bench", "libregion_balance.so"),
            ["scenarios/flat_fault.yaml", "--set", "geometry.nx=32", "--set",
             "geometry.block_rows=16", "--set", "time.duration=50"], 2,
            ["--parallel-min-items", "1", "--parallel-min-pairs", "1"])

    def test_every_region_adds_up(self):
        regions = self.report["regions"]
        self.assertGreater(len(regions), 3)
        for r in regions:
            self.assertGreater(r["calls"], 0, r)
            # each thread's time runs from the region's start to its own end: within the wall
            # time (clock reads of one monotonic clock, a microsecond's slack)
            for t in (0, 1):
                self.assertGreater(r["thread_s"][t], 0.0, r)
                self.assertLessEqual(r["thread_s"][t], r["wall_s"] + 1e-6, r)
            self.assertAlmostEqual(r["main_wait_s"], r["wall_s"] - r["thread_s"][0], places=5)
            self.assertEqual(r["thread_s"][2:], [0.0] * 6, r)  # a team of two
        self.assertAlmostEqual(self.report["wall_s"], sum(r["wall_s"] for r in regions), places=4)
        self.assertGreater(self.report["particle_steps_per_second"], 0.0)

    @unittest.skipIf(shutil.which("addr2line") is None, "binutils' addr2line is not installed")
    def test_the_bond_pass_is_a_region_of_its_own_named(self):
        named = [r for r in self.report["regions"] if "bond_pass" in r["name"]]
        self.assertEqual(len(named), 1, [r["name"] for r in self.report["regions"]])
        # once per force evaluation: once per step, and again at a redone step's start
        self.assertGreaterEqual(named[0]["calls"], self.report["steps"])
        self.assertLessEqual(named[0]["calls"], 2 * self.report["steps"] + 1)


if __name__ == "__main__":
    BUILD, SRC = sys.argv[1], sys.argv[2]
    unittest.main(argv=sys.argv[:1], verbosity=2)
