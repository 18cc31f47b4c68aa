// The shape of a flown path: what makes a flight longer than it needs to be
// (issue 12, item 5). An orderly sweep goes round the building once or twice
// and changes height a few times; a scribble climbs up and down and turns
// back round the building again and again. MeasurePathShape puts numbers on
// both, from the positions the flight logged (trajectory.csv's rows, also
// after a resume), for report.json (`path_shape`).
#pragma once

#include <vector>

#include <Eigen/Core>

namespace predrecon::client {

struct PathShapeOptions {
  double vertical_reversal_m = 1.0;     // a change of vertical sense counts once it has gone this far
  double angular_reversal_deg = 30.0;   // a change of sense round the centre counts once it has gone this far
  double min_radius_m = 1.0;            // nearer the centre than this, the angle round it is not followed
};

struct PathShape {
  double length_m = 0;          // the polyline's length
  double horizontal_m = 0;      // its length projected on the ground
  double climb_m = 0;           // the rises, summed
  double descent_m = 0;         // the falls, summed
  int vertical_reversals = 0;   // up to down or down to up (each leg at least vertical_reversal_m)
  double turns = 0;             // the angle travelled round the centre, either sense, in full turns
  double net_turns = 0;         // the same, signed (counter-clockwise positive)
  int angular_reversals = 0;    // changes of sense round the centre (each leg at least angular_reversal_deg)
};

// `points`: the path in order; `centre`: the building's centre on the ground.
PathShape MeasurePathShape(const std::vector<Eigen::Vector3d>& points, const Eigen::Vector2d& centre,
                           const PathShapeOptions& options = {});

}  // namespace predrecon::client
