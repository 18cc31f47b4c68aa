"""Reading recorded-mission files (.prmission) from Python.

The format (proto/predrecon/v1/mission.proto, docs/api.md): a sequence of
records, each a varint byte length followed by a serialised
predrecon.v1.MissionRecord; the first record holds the header, every later one
a planning cycle. This is the same reader as core/recorded_mission.cc: a clean
end of file ends the cycles, a truncated or corrupt record raises
RecordedMissionError (the cycles before it have been yielded). A plan
request's prediction left out of the file because it equals the predict
response's (plan_prediction_is_predict_response) is put back. Maps sent as
deltas (plan_request.map.base set) stay deltas: the C++ reader
(ReadRecordedMission) resolves them into whole maps.
"""

from predrecon.v1 import mission_pb2


class RecordedMissionError(Exception):
    """The file is not a recorded mission, or a record is truncated or corrupt."""


def _read_varint(data, pos):
    """Decodes a base-128 varint at data[pos:]; returns (value, next position)."""
    value = 0
    shift = 0
    while True:
        if pos >= len(data):
            raise RecordedMissionError("truncated record length")
        byte = data[pos]
        pos += 1
        value |= (byte & 0x7F) << shift
        if not byte & 0x80:
            return value, pos
        shift += 7
        if shift >= 64:
            raise RecordedMissionError("record length varint longer than 10 bytes")


def _records(data, path):
    pos = 0
    index = 0
    while pos < len(data):
        try:
            size, start = _read_varint(data, pos)
        except RecordedMissionError as e:
            raise RecordedMissionError(f"{path}: record {index}: {e}") from None
        end = start + size
        if end > len(data):
            raise RecordedMissionError(
                f"{path}: record {index} is truncated ({size} bytes promised, {len(data) - start} left)")
        record = mission_pb2.MissionRecord()
        try:
            record.ParseFromString(data[start:end])
        except Exception as e:  # google.protobuf.message.DecodeError
            raise RecordedMissionError(f"{path}: record {index} is corrupt: {e}") from None
        yield record
        pos = end
        index += 1


class RecordedMission:
    """A recorded mission read whole: .header (RecordedMissionHeader) and
    .cycles (a list of RecordedPlanningCycle)."""

    def __init__(self, header, cycles):
        self.header = header
        self.cycles = cycles


def read(path):
    """Reads the recorded mission at `path`.

    Raises FileNotFoundError when it cannot be opened and RecordedMissionError
    when it does not start with a header record of format_version 1 or when a
    record is truncated or corrupt.
    """
    with open(path, "rb") as f:
        data = f.read()
    records = _records(data, path)
    first = next(records, None)
    if first is None or first.WhichOneof("record") != "header":
        raise RecordedMissionError(f"{path}: not a recorded mission (no header record)")
    if first.header.format_version != 1:
        raise RecordedMissionError(f"{path}: unsupported format_version {first.header.format_version}")
    cycles = []
    for i, record in enumerate(records, start=1):
        if record.WhichOneof("record") != "cycle":
            raise RecordedMissionError(f"{path}: record {i} is not a planning cycle")
        cycle = record.cycle
        # The writer keeps a plan's prediction once when it is the predicted one.
        if cycle.plan_prediction_is_predict_response:
            cycle.plan_request.predicted_surface.CopyFrom(cycle.predict_response.predicted_surface)
            cycle.plan_prediction_is_predict_response = False
        cycles.append(cycle)
    return RecordedMission(first.header, cycles)
