"""ctest python_recorded_mission: predrecon.recorded_mission (python/) reads
the length-delimited format of core/recorded_mission.cc. Given a recording
written by predrecon-fly (C++), it checks the header and cycles parse; on
files it writes itself it checks the clean end, truncation, a bad header and
an unsupported version. Exit 77 (skip) when protobuf is missing.

  python3 recorded_mission_test.py BUILD_PYTHON_DIR [RECORDING]
"""
import os
import sys
import tempfile
import unittest

sys.path.insert(0, sys.argv[1])
RECORDING = sys.argv[2] if len(sys.argv) > 2 else ""
try:
    from predrecon import recorded_mission
    from predrecon.v1 import mission_pb2
except ImportError as e:
    print(f"SKIP: cannot import the generated Python client from {sys.argv[1]}: {e}")
    sys.exit(77)


def varint(n):
    out = bytearray()
    while True:
        b = n & 0x7F
        n >>= 7
        if n:
            out.append(b | 0x80)
        else:
            out.append(b)
            return bytes(out)


def record(message):
    data = message.SerializeToString()
    return varint(len(data)) + data


def header_record(version=1):
    r = mission_pb2.MissionRecord()
    r.header.format_version = version
    r.header.drone_id = "drone-7"
    r.header.scene = "box_house"
    return record(r)


def cycle_record(i):
    r = mission_pb2.MissionRecord()
    r.cycle.cycle = i
    r.cycle.time_s = 2.5 * i
    r.cycle.plan_request.drone_id = "drone-7"
    r.cycle.plan_request.request_id = "r%d" % i
    return record(r)


class RecordedMissionTest(unittest.TestCase):
    def write(self, data):
        f = tempfile.NamedTemporaryFile(suffix=".prmission", delete=False)
        f.write(data)
        f.close()
        self.addCleanup(os.unlink, f.name)
        return f.name

    def test_round_trip(self):
        path = self.write(header_record() + b"".join(cycle_record(i) for i in range(3)))
        m = recorded_mission.read(path)
        self.assertEqual(m.header.drone_id, "drone-7")
        self.assertEqual([c.cycle for c in m.cycles], [0, 1, 2])
        self.assertEqual(m.cycles[2].plan_request.request_id, "r2")
        self.assertAlmostEqual(m.cycles[1].time_s, 2.5)

    def test_truncated_last_record(self):
        data = header_record() + cycle_record(0) + cycle_record(1)
        path = self.write(data[:-3])
        with self.assertRaisesRegex(recorded_mission.RecordedMissionError, "record 2 is truncated"):
            recorded_mission.read(path)

    def test_no_header(self):
        path = self.write(cycle_record(0))
        with self.assertRaisesRegex(recorded_mission.RecordedMissionError, "no header record"):
            recorded_mission.read(path)

    def test_empty_file(self):
        with self.assertRaisesRegex(recorded_mission.RecordedMissionError, "no header record"):
            recorded_mission.read(self.write(b""))

    def test_unsupported_version(self):
        with self.assertRaisesRegex(recorded_mission.RecordedMissionError, "format_version 2"):
            recorded_mission.read(self.write(header_record(version=2)))

    def test_second_header_is_not_a_cycle(self):
        path = self.write(header_record() + cycle_record(0) + header_record())
        with self.assertRaisesRegex(recorded_mission.RecordedMissionError, "record 2 is not a planning cycle"):
            recorded_mission.read(path)

    def test_missing_file(self):
        with self.assertRaises(FileNotFoundError):
            recorded_mission.read("/nonexistent/x.prmission")

    @unittest.skipUnless(RECORDING, "no recording given")
    def test_recording_written_by_predrecon_fly(self):
        m = recorded_mission.read(RECORDING)
        self.assertEqual(m.header.format_version, 1)
        self.assertEqual(m.header.scene, "box_house")
        self.assertGreater(len(m.cycles), 0)
        self.assertEqual([c.cycle for c in m.cycles], list(range(len(m.cycles))))
        for c in m.cycles:
            self.assertEqual(c.plan_request.drone_id, m.header.drone_id)
            self.assertGreater(c.plan_request.map.ByteSize(), 0)


if __name__ == "__main__":
    unittest.main(argv=[sys.argv[0], "-v"])
