// Dense multi-view stereo on the CPU with known poses (COLMAP's dense MVS
// needs CUDA, and Debian's COLMAP has none), for scoring a mission's images:
//
//   1. neighbour views per reference image: the views that see the
//      reference's scene point (its optical axis at an estimated depth) with
//      a triangulation angle in a useful band (default 5..40 degrees, best
//      near 15), look the same way within 60 degrees and do not duplicate
//      an already chosen direction;
//   2. per (reference, neighbour) pair: rectification with the known
//      relative pose (cv::stereoRectify), disparity by semi-global matching
//      (cv::StereoSGBM) over the disparity range of the reference's depth
//      band (from the mission's map.ply when the dataset has one, else from
//      the camera geometry: SelectNeighbours), and the depth of every
//      reference pixel from it;
//   3. the reference's depth map: per pixel, the depth most pairs agree on
//      (within a relative tolerance; at least `min_pair_support` pairs);
//      the maps go to a work folder as float16 files;
//   4. a geometric consistency filter: a reference depth survives where the
//      depth maps of at least `min_consistent_views` other views agree with
//      it (the point, projected into the other view, meets a depth there
//      within the relative tolerance), as COLMAP's and MVSNet's fusion do;
//      this removes SGBM's smear across silhouettes and mismatches;
//   5. fusion: the surviving depths are back-projected into the world,
//      coloured from the reference, and accumulated in a voxel grid (one
//      point per voxel, the centroid), so memory grows with the surface,
//      not with the number of images;
//   6. statistical outlier removal.
//
// References run in parallel on `threads` std::threads, one reference per
// thread at a time (pass 1: its image, its neighbours' images and the pair
// depth maps; pass 2: its depth map and its neighbours'). Images may be
// processed at a reduced resolution (`scale`).
//
// Frames: dataset poses T_W_C (dataset.h); the cloud is in the world frame W,
// metres. Thread-safety: RunMvs may be called from several threads.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "eval/recon/cloud.h"
#include "eval/recon/dataset.h"

namespace predrecon::recon {

struct NeighbourOptions {
  int max_neighbours = 4;  // pairs per reference
  double min_triangulation_angle_rad = 5.0 * M_PI / 180.0;
  double max_triangulation_angle_rad = 40.0 * M_PI / 180.0;
  double preferred_triangulation_angle_rad = 15.0 * M_PI / 180.0;  // score peak
  double max_view_angle_rad = 60.0 * M_PI / 180.0;  // between the optical axes
  double min_overlap = 0.4;  // share of the reference's 5x5 pixel grid (at the depth estimate) the neighbour sees
  // Chosen neighbours differ in direction (seen from the scene point) by at least this much.
  double min_separation_rad = 4.0 * M_PI / 180.0;
  // Depth assumed where the optical axes of the views do not converge
  // anywhere (e.g. a straight flight past a wall), metres.
  double fallback_depth_m = 8.0;
  // Take each view's depth estimate and range from the dataset's map
  // (Dataset::prior_points_m) when it has one and the view sees enough of it.
  bool use_depth_prior = true;

  absl::Status Validate() const;
};

struct Neighbour {
  int view = 0;  // index into Dataset::views
  double triangulation_angle_rad = 0.0;
  double baseline_m = 0.0;
  double overlap = 0.0;
  double score = 0.0;
};

struct ViewNeighbours {
  double depth_estimate_m = 0.0;  // along the reference's optical axis
  // Depth range from the prior map (0, 0: none; MvsOptions' factors of the estimate apply).
  double depth_near_m = 0.0;
  double depth_far_m = 0.0;
  std::vector<Neighbour> neighbours;  // best first
};

// Neighbours of every view of `dataset`. Depth estimates: with a prior map,
// the median depth of the map's nearest points over a 32 x 24 grid of the
// view (its 2nd..98th percentiles, widened by 20 %, give the range);
// without one, where the optical axes of views converge at an angle
// (orbits), or the depth along the axis of the point nearest to all axes.
// Deterministic.
std::vector<ViewNeighbours> SelectNeighbours(const Dataset& dataset, const NeighbourOptions& options = {});

struct MvsProgress {
  int stage = 1;                 // 1: depth maps, 2: consistency and fusion
  const char* stage_name = "";  // "depth maps", "fusion"
  int done = 0;                  // references done in this stage
  int stage_total = 0;
  int overall_done = 0;          // over both stages
  int overall_total = 0;
};

struct MvsOptions {
  // Images are resized by this factor before matching (0.5: half the width
  // and height, a quarter of the pixels); intrinsics follow.
  double scale = 1.0;
  int threads = 0;  // <= 0: hardware concurrency
  NeighbourOptions neighbours;

  // Depth band searched per pair, as factors of the reference's depth
  // estimate, clamped to [min_depth_m, max_depth_m].
  double near_factor = 0.45;
  double far_factor = 2.0;
  double min_depth_m = 0.3;
  double max_depth_m = 200.0;
  int max_disparities = 320;  // at most this many disparities per pair (the near end gives way)

  // Rectification: cv::stereoRectify's alpha (0: only valid pixels, 1: all
  // source pixels kept).
  double rectify_alpha = 1.0;

  // StereoSGBM (cv::StereoSGBM::create; P1 = 8 c b^2, P2 = 32 c b^2 for c colour channels).
  int block_size = 3;
  int uniqueness_ratio = 10;
  int speckle_window = 100;
  int speckle_range = 2;
  int disp12_max_diff = 1;
  int pre_filter_cap = 31;

  // Consistency: pairs that must agree on a pixel in the reference's own
  // depth map, other views' depth maps that must confirm it, and the
  // relative depth tolerance of both.
  int min_pair_support = 1;
  int min_consistent_views = 2;
  double depth_tolerance = 0.01;

  // Edges: a depth is dropped when a pixel within edge_px (Chebyshev) has no
  // depth or differs by more than edge_jump (relative) per pixel of distance.
  // SGBM's matching windows straddle silhouettes and smear the near depth
  // over the far side ("foreground fattening"); this trims that fringe.
  int edge_px = 0;
  double edge_jump = 0.03;

  // Fusion voxel (metres) and how many depth samples a voxel needs.
  double fusion_voxel_m = 0.025;
  int min_voxel_samples = 1;

  // Statistical outlier removal (0 neighbours: off).
  int outlier_neighbours = 8;
  double outlier_std_ratio = 2.0;

  // Folder for the depth maps between the passes (created; files
  // depth_<index>.f16 are left there). Empty: a fresh temporary folder,
  // removed at the end.
  std::string work_dir;

  // Called after every reference of each pass, from the worker threads one
  // at a time.
  std::function<void(const MvsProgress&)> progress;

  absl::Status Validate() const;
};

struct MvsSummary {
  int images = 0;
  int references_with_points = 0;
  int pairs = 0;
  double scale = 1.0;
  int width_px = 0;  // processed size of the first camera
  int height_px = 0;
  int64_t depth_samples = 0;  // consistent reference pixels, all references
  int64_t fused_points = 0;   // voxels before outlier removal
  int64_t outliers_removed = 0;
  double seconds = 0.0;         // all of it
  double depth_seconds = 0.0;   // pass 1 (neighbours, rectification, SGBM)
  double fusion_seconds = 0.0;  // pass 2 (consistency, fusion)
  double outlier_seconds = 0.0;
};

// Reconstructs the dataset. Errors: kInvalidArgument for bad options or an
// empty dataset; kDataLoss for an image that cannot be read or whose size
// is not its camera's (naming it); kUnavailable when the work folder cannot
// be created or written.
absl::StatusOr<ColoredCloud> RunMvs(const Dataset& dataset, const MvsOptions& options, MvsSummary* summary = nullptr);

}  // namespace predrecon::recon
