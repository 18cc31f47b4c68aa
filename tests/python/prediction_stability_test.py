"""ctest python_prediction_stability: predrecon.prediction_stability (python/)
measures how much consecutive predictions of a recording differ. On cycles it
builds itself: the same prediction twice moves 0 %, a prediction shifted by a
cell moves 100 %, cells next to where the map grew are left out, clouds that
are not input + fine prediction are refused; on predrecon-fly's recording the
command line runs and every figure is a share. Exit 77 (skip) when protobuf is
missing.

  python3 prediction_stability_test.py BUILD_PYTHON_DIR [RECORDING]
"""
import contextlib
import io
import struct
import sys
import unittest

sys.path.insert(0, sys.argv[1])
RECORDING = sys.argv[2] if len(sys.argv) > 2 else ""
try:
    from predrecon import prediction_stability as ps
    from predrecon import recorded_mission
    from predrecon.v1 import geometry_pb2
except ImportError as e:
    print(f"SKIP: cannot import the generated Python client from {sys.argv[1]}: {e}")
    sys.exit(77)


def cloud(input_points, fine_points):
    assert len(input_points) == len(fine_points)
    c = geometry_pb2.PointCloud()
    flat = [v for p in list(input_points) + list(fine_points) for v in p]
    c.xyz_f32le = struct.pack("<%df" % len(flat), *flat)
    return c


# A wall of 0.5 m cells: x in 0..9 cells, z in 0..3, at y = 2 m.
WALL = [(0.25 + 0.5 * i, 2.1, 0.25 + 0.5 * k) for i in range(10) for k in range(4)]
# The map's surface: the front of the building, far from the wall.
FRONT = [(0.25 + 0.5 * i, -5.1, 0.25 + 0.5 * k) for i in range(10) for k in range(4)]


class PredictionStabilityTest(unittest.TestCase):
    def test_the_same_prediction_does_not_move(self):
        r = ps.compare(cloud(FRONT, WALL), cloud(FRONT, WALL))
        self.assertEqual(r["moved"], 0.0)
        self.assertEqual(r["all_moved"], 0.0)
        self.assertEqual(r["cells"], 40)

    def test_a_prediction_shifted_by_a_cell_moves_entirely(self):
        shifted = [(x, y + 0.5, z) for (x, y, z) in WALL]
        r = ps.compare(cloud(FRONT, WALL), cloud(FRONT, shifted))
        self.assertEqual(r["moved"], 1.0)
        self.assertEqual(r["all_moved"], 1.0)

    def test_half_the_cells_moved(self):
        half = WALL[:20] + [(x, y + 1.0, z) for (x, y, z) in WALL[20:]]
        r = ps.compare(cloud(FRONT, WALL), cloud(FRONT, half))
        self.assertAlmostEqual(r["moved"], 1.0 - 20 / 60)

    def test_cells_next_to_map_growth_are_left_out(self):
        # The map grew at the wall (the second input has the wall's cells), and
        # the prediction there moved by a cell: counted everywhere, not where
        # the map stayed the same.
        grown_input = FRONT[:20] + WALL[:20]
        moved_wall = [(x, y + 0.5, z) for (x, y, z) in WALL]
        r = ps.compare(cloud(FRONT, WALL), cloud(grown_input, moved_wall))
        self.assertGreater(r["all_moved"], 0.9)
        self.assertGreater(r["cells_near_growth"], 0)
        # Only the half of the wall the map grew at moved: nothing moved elsewhere.
        grown_there = FRONT[:20] + WALL[20:]
        r = ps.compare(cloud(FRONT, WALL), cloud(grown_there, WALL[:20] + moved_wall[20:]))
        self.assertEqual(r["moved"], 0.0)
        self.assertAlmostEqual(r["all_moved"], 1.0 - 20 / 60)

    def test_a_cloud_that_is_not_input_plus_prediction_is_refused(self):
        c = geometry_pb2.PointCloud()
        c.xyz_f32le = struct.pack("<9f", *range(9))
        with self.assertRaisesRegex(ValueError, "3 points"):
            ps.split_prediction(c)

    def test_bad_cell_size_is_a_usage_error(self):
        with contextlib.redirect_stderr(io.StringIO()), self.assertRaises(SystemExit) as e:
            ps.main(["--cell_m=0", "x.prmission"])
        self.assertEqual(e.exception.code, 2)

    def test_a_missing_recording_is_an_error_not_a_crash(self):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            self.assertEqual(ps.main(["/nonexistent/x.prmission"]), 1)
        self.assertIn("/nonexistent/x.prmission", err.getvalue())

    @unittest.skipUnless(RECORDING, "no recording given")
    def test_recording_written_by_predrecon_fly(self):
        rows = ps.stability(recorded_mission.read(RECORDING))
        self.assertGreater(len(rows), 0)
        for r in rows:
            self.assertGreaterEqual(r["moved"], 0.0)
            self.assertLessEqual(r["moved"], 1.0)
            self.assertGreater(r["dt_s"], 0.0)
            self.assertGreater(r["cells"], 0)
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            self.assertEqual(ps.main(["--cycles", RECORDING]), 0)
        self.assertIn("pairs of cycles", out.getvalue())


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
