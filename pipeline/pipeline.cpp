// SPDX-License-Identifier: Apache-2.0
// The pipeline: detection, refinement, matching, reconstruction, pose and ranking for one pair.
#include "pipeline/pipeline.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <exception>
#include <memory>
#include <numeric>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>

#include "pipeline/best_label.hpp"
#include "pipeline/edge_on_plane.hpp"
#include "pipeline/edge_refiner.hpp"
#include "pipeline/label_detector.hpp"
#include "pipeline/label_matcher.hpp"
#include "pipeline/occlusion_check.hpp"
#include "pipeline/photometric_refiner.hpp"
#include "pipeline/pixel_rays.hpp"
#include "pipeline/reconstruction.hpp"

namespace labelpose {
namespace {

using Clock = std::chrono::steady_clock;
double ms_since(Clock::time_point t) {
  return std::chrono::duration<double, std::milli>(Clock::now() - t).count();
}

// Assumed disparity noise of a SIFT keypoint, sets the scale of the robust plane threshold.
constexpr double kFeatureSigmaPx = 0.3;
// Assumed disparity noise of a refined label corner.
constexpr double kCornerSigmaPx = 0.15;
// A label outline (found by the detector, or re-found in the other image) must be an edge along
// this share of every side (an occluded or out-of-image stretch of a side is not): the share under
// which the edge refiner calls a side weak.
constexpr double kMinSideSupport = kWeakSideSupport;
// A plane keeps each consistent stereo corner within this many depth sigmas (+0.5 mm).
constexpr double kCornerAgreementSigmas = 6.0;
// Corners of a real label meet at right angles: |cos| of the worst 3D corner angle, at most.
constexpr double kMaxCornerCos = 0.3;
// The largest angle (rad) the corners' depth noise may excuse (45 degrees).
constexpr double kMaxAngleNoise = 0.785;
// Reject labels whose corners disagree between the images (the occlusion test): 2+ corner pairs
// off the epipolar line, or four corners that are not a planar right-angled outline. Off, such
// corners would only be left out of the plane.
constexpr bool kRejectInconsistentCorners = true;

// A quad after full-resolution refinement, with its corners in normalised coordinates.
struct RefinedQuad {
  LabelQuad quad;
  std::array<cv::Point2d, 4> normalised{};
  /// Side k (corner k to k+1) is not one straight edge along most of its length (edge support
  /// below kMinSideSupport); the two sides at a cut corner never are.
  std::array<bool, 4> weak_side{};
  /// The edge refiner's edge_support and edge_gap per side, which weak_side is read from: whole
  /// when it did not run, bare when it found no four sides.
  std::array<double, 4> edge_support{1, 1, 1, 1};
  std::array<double, 4> edge_gap{};
  /// False when the edge refiner found no four straight sides (too few edge points on one, or
  /// corners far from the detector's): every side then counts as weak, the outline goes on with
  /// the detector's corners, and the other image's outline must find it again.
  bool edges_fitted = true;
  /// The edge refiner's blur of the outline (QuadRefinement::edge_blur_px; 0: not fitted).
  double edge_blur_px = 0;
  bool ok = false;
};

// Weak sides an outline's fit may leave and still be taken. An occluding box's corner over a
// side weakens it; so do print next to the outline, the edge of the box close by, or a poor
// start from the detector. reconstruct() tells them apart once the outlines are paired: it finds
// the weak image's outline again from the other image's, and only an occluder keeps it weak.
// A fit with more weak sides is set aside, and the outline goes on as one without a fit.
constexpr int kMaxWeakSidesPerImage = 2;
// Half width of the band the edge refiner searches when it starts from an outline carried over
// from the other image through the plane (px): that start is within a fraction of a pixel.
constexpr double kTransferredBandPx = 1.5;
// Edge support every side of an outline found again that way must reach. Edge support says
// whether a side is there, not whether something hides part of the label: on a small label at
// 1.5 m a side is 20-40 profiles, and print next to the outline or the box edge close by moves a
// few of them off the line. Hiding is the occlusion check's to say (kMaxDisagreeingShare), which
// compares the label's pixels in both images. With that check this was lowered from 0.85 for
// every side and 0.9 for the sides that were weak (bench seeds 1-5, docs/performance.md).
constexpr double kTransferredSideSupport = 0.7;
// A side weak in both images has something over it in both views, unless both show it as edge at
// kTransferredSideSupport with no gap in the edge longer than this share of the side (edge_gap). An
// occluder hides a stretch in one piece (on bench seeds 1-5: a box corner over a label's corner,
// 0.28 of the side without any edge; an outline of no label, 0.19); the far side of a steeply
// tilted label, or print along a side, moves points off the line here and there (0.03 at most).
constexpr double kMaxEdgeGap = 0.15;
// A side weak in one image is found again there from the other image's outline (above). Where
// that outline is not whole at the edge refiner's gradient floor, it is sought a second time with
// a lower floor and a wider support distance. The paper-cardboard step of a label on a light box
// under dim light can be 10-20 grey levels (rendered: paper 200-240 on cardboard 110-160, times
// the light). In a simulation of one profile (noise sigma 2.5, blur 0.8 px as in the right
// camera, docs/performance.md, stop 29) the gradient noise is 3.1 grey levels a px; a 15-level
// step peaks at 8 or more (EdgeRefinerOptions::min_gradient) in 54 % of the profiles and at 5 or
// more in 96 %, and its edge positions scatter by 0.61 px rms: 63 % within 0.5 px of the edge,
// 80 % within 0.75 px. Inside the 1.5 px band, where the outline is expected, a floor of 5 is
// 1.6 sigma of that noise.
constexpr double kFaintEdgeGradient = 5;
constexpr double kFaintEdgeSupportPx = 0.75;

// How far (px, across the edge) the other image may put an edge at a cut corner found inside a
// box's region from where the label's plane carries it (pipeline/edge_on_plane.hpp). A box over
// the label's corner, 60 mm closer than the label, puts its edge 1.3 px off at 1.5 m with a 50 mm
// baseline, times the sine of the edge's angle to the epipolar lines; the plane and the edge's
// position on the mean profile are good to a tenth of a pixel.
constexpr double kMaxCutEdgeOffsetPx = 0.5;
// The least a box lying over a label's corner is closer to the cameras than the label: it rests
// on the label's box or on others around it, so its top is at least a carton's height above the
// label's (mm). The renderer's occluders are 60-160 mm closer.
constexpr double kMinOccluderLiftMm = 60;
// The disparity such a box must add (px) for the test above to see its edge: six times the
// offset allowed, so that an edge at 10 degrees or more to the epipolar lines shows. At 1.5 m
// with a 50 mm baseline a 60 mm lift adds 1.3 px, and a box's edge over a label's corner is no
// more than a chamfer to the cameras; at 0.85 m with 100 mm it adds 8 px.
constexpr double kMinOccluderDisparityPx = 6 * kMaxCutEdgeOffsetPx;
// Why a pair with a cut corner found inside a box is dropped; the other image's outline is then
// looked for as one found in that image only.
constexpr const char* kCutCornerUnresolved =
    "its cut corner, found inside a box, may be a box's edge: too far for the rig to tell";
constexpr const char* kCutCornerOffPlane =
    "its cut corner, found inside a box, has an edge off the label's plane";

// Whether the rig tells a box over a label's corner at depth z_mm from a chamfer: the disparity
// (px) that a box kMinOccluderLiftMm closer adds to the label reaches kMinOccluderDisparityPx.
bool occluder_resolved(const StereoCalibration& c, double z_mm) {
  const double closer = std::max(1.0, z_mm - kMinOccluderLiftMm);
  return c.M1(0, 0) * c.baseline_mm() * (1.0 / closer - 1.0 / z_mm) >= kMinOccluderDisparityPx;
}

// The three edges at a cut corner, as the detector found them: the chamfer, and the two sides
// that lead to it, each from its other corner to the chamfer's end on it.
std::array<std::array<cv::Point2d, 2>, 3> edges_at_cut(const LabelQuad& q) {
  const cv::Point2d& prev = q.corners_px[(q.cut_index + 3) % 4];
  const cv::Point2d& next = q.corners_px[(q.cut_index + 1) % 4];
  const cv::Point2d& a = q.chamfer_px[0];
  const cv::Point2d& b = q.chamfer_px[1];
  // Chamfer end a lies on one of the two sides: the one whose far corner is nearer to it.
  const bool a_on_prev =
      cv::norm(a - prev) + cv::norm(b - next) <= cv::norm(a - next) + cv::norm(b - prev);
  return {{{a, b}, {a_on_prev ? prev : next, a}, {a_on_prev ? next : prev, b}}};
}

// Side k (corner k to k+1) ends at the chamfer of a cut corner at `cut` (-1: none): it is
// shortened, so its edge support does not say whether something is over it.
bool side_at_cut(int k, int cut) { return cut >= 0 && (k == cut || (k + 1) % 4 == cut); }

// Side k of an outline with a cut corner at `cut` (-1: none) is weak: not at the cut, and with
// its edge support under `bar`.
bool side_weak(const std::array<double, 4>& support, int k, int cut, double bar = kMinSideSupport) {
  return !side_at_cut(k, cut) && support[k] < bar;
}

// No side of the outline is weak at `bar`.
bool sides_whole(const std::array<double, 4>& support, int cut, double bar = kMinSideSupport) {
  for (int k = 0; k < 4; ++k)
    if (side_weak(support, k, cut, bar)) return false;
  return true;
}

// A corner the detector took for a cut one is not cut when the outline, fitted to a corner there,
// has both sides at it at this edge support. A chamfer takes 15-30 % of the short side off both
// sides (tests/support/scene_renderer.cpp); with the edge refiner's corner margins (6 % of the
// side at each end) that leaves the short side at 0.90 at most.
constexpr double kUncutCornerSupport = 0.95;

// The detector's outline with one corner astray: MSER's region of a label runs into a light box or
// a neighbour's margin where the two are nearly as bright, and the polygon's corner lands there,
// 10-40 px out (10 of the 15 close-geometry misses "four straight edges in neither image" on bench
// seeds 1-12, docs/performance.md, stop 30); the edge refiner, started 10 px or more off a side,
// finds no four sides. The other three corners are the label's. The fourth is put where they make
// a parallelogram (a label not steeply tilted is nearly one in the image) and the outline fitted
// from there; it is taken only whole, every side at kMinSideSupport: a corner hidden by an occluder
// keeps its sides short. A corner taken for a cut one is the only one tried there; the outline
// found is then not cut. Returns the best fit (by its weakest side), or one with ok false.
QuadRefinement refit_stray_corner(const cv::Mat& gray, LabelQuad& quad, const cv::Matx33d& M,
                                  const cv::Mat& D, const EdgeRefinerOptions& options) {
  const std::array<cv::Point2d, 4>& c = quad.corners_px;
  QuadRefinement best;
  double best_support = 0;
  for (int k = 0; k < 4; ++k) {
    if (quad.cut_corner && k != quad.cut_index) continue;
    std::array<cv::Point2d, 4> start = c;
    start[k] = c[(k + 3) % 4] + c[(k + 1) % 4] - c[(k + 2) % 4];
    // Within the band, the first fit already started there.
    if (cv::norm(start[k] - c[k]) < options.search_px) continue;
    QuadRefinement q = refine_quad_edges(gray, start, M, D, options);
    if (!q.ok) continue;
    const double weakest = *std::min_element(q.edge_support.begin(), q.edge_support.end());
    if (weakest < kMinSideSupport || weakest <= best_support) continue;
    if (quad.cut_corner &&
        std::min(q.edge_support[k], q.edge_support[(k + 3) % 4]) < kUncutCornerSupport)
      continue;
    best = std::move(q);
    best_support = weakest;
  }
  if (best.ok && quad.cut_corner) {
    quad.cut_corner = false;
    quad.cut_index = -1;
    quad.cut_unconfirmed = false;
  }
  return best;
}

// A label found in one image only: where the other image shows it is searched for along the
// epipolar line of its centroid by normalised cross-correlation with its own patch, over the depths
// of the labels already found in the frame (kRecoverDepthMargin either side). The detector misses
// a label in one view when its outline touches a neighbour there or its region breaks up at that
// view's noise; the other view already says what it looks like and the epipolar line where it is.
constexpr double kRecoverMinNcc = 0.6;
constexpr double kRecoverDepthMargin = 0.25;
// Without a label found in the frame, the depths searched (mm).
constexpr double kRecoverMinDepthMm = 250, kRecoverMaxDepthMm = 5000;
// A recovered outline's area may differ from the one it was found from by this factor at most.
constexpr double kRecoverAreaRatio = 1.6;
// Edge support every side of a recovered outline must reach: the detector missed the label in
// this image, and an occluder over a side is one reason it may have; the occlusion check has the
// last word (0.9 before it).
constexpr double kRecoverSideSupport = 0.6;

// The occlusion check (check_occlusion): a label is not reported when, in one of its quarters,
// more than this share of the pixels disagree between the two images by more than
// kDisagreeingGrey (or five times the residual's own spread, when that is more). Paper and
// cardboard are some 40 grey levels or more apart; the residual of a label seen whole by both
// cameras is 2-3 grey levels after the check's smoothing. On bench seeds 1-5 (both geometries,
// about 2,300 labels) it refused 13 false positives and no true one (docs/performance.md).
constexpr double kDisagreeingGrey = 15;
constexpr double kMaxDisagreeingShare = 0.02;
// ... and when this many pixels or more of the band along its outline disagree within one
// stretch of it (OcclusionCheck::outline_disagreeing): a closer box that clips a corner or a side
// hides a sliver of a few dozen pixels, too few for any quarter's share. On bench seeds 1-12 (both
// geometries, about 5,600 labels) no label seen whole had one such pixel; it refuses 13 of the
// 34 false positives (docs/performance.md, stop 33).
constexpr int kMinOutlineDisagreeing = 3;

// The edge refiner places an outline further out the blurrier its image (print just inside the
// outline takes gradient from the inner half of the centroid's window): fully visible labels of
// ten bench scenes, close geometry, corners 0.05 px out at a blur of 0.5 px and 0.46 px out at
// 1.2 px. Two cameras focused differently see the same label's outline apart by the difference,
// which the corner-pair and plane tests take for a wrong pair: with blurs 0.5 / 1.2 px, recall at
// the paper geometry fell from 96 % to 72 % (bench seed 1). Where the outlines' median blur
// differs by more than this between the images (as the blur the sharper image lacks,
// sqrt(b^2 - a^2)), the sharper image is smoothed to the other's before its outlines are refined
// and for every stage after; detection keeps the image as taken. Bench seeds 1-4, blur 0.5 / 1.2
// px: recall 76.2 -> 85.5 % (paper geometry), 89.2 -> 96.8 % (close). Below this, at 0.6 / 0.8
// and 0.6 / 0.9 px, smoothing lost as many labels as it won or more (docs/performance.md, stop 34).
constexpr double kMatchBlurMinPx = 0.7;

// The median edge blur of the outlines the refiner fitted (px), 0 when it fitted none.
double median_edge_blur(const std::vector<RefinedQuad>& quads) {
  std::vector<double> b;
  b.reserve(quads.size());
  for (const auto& q : quads)
    if (q.ok && q.edge_blur_px > 0) b.push_back(q.edge_blur_px);
  if (b.empty()) return 0;
  std::nth_element(b.begin(), b.begin() + static_cast<std::ptrdiff_t>(b.size() / 2), b.end());
  return b[b.size() / 2];
}

// The pixel offset, in the other image, at which the patch of `quad` (image `from`) correlates
// best with `to` along the epipolar line of its centroid, for depths in [z_lo, z_hi] (mm, in the
// `from` camera's frame). False when no position reaches kRecoverMinNcc.
bool search_epipolar(const cv::Mat& from, const cv::Mat& to, const LabelQuad& quad,
                     const cv::Point2d& centroid_normalised, const StereoCalibration& c,
                     bool left_to_right, double z_lo, double z_hi, cv::Point2d& offset) {
  const cv::Rect image(0, 0, from.cols, from.rows);
  const cv::Rect patch =
      cv::boundingRect(std::vector<cv::Point2f>(quad.corners_px.begin(), quad.corners_px.end())) &
      image;
  if (patch.width < 8 || patch.height < 8) return false;
  // Projections of the centroid's ray at inverse depths one pixel of disparity or less apart.
  const cv::Vec3d ray(centroid_normalised.x, centroid_normalised.y, 1.0);
  const cv::Matx33d R = left_to_right ? c.R : c.R.t();
  const cv::Vec3d T = left_to_right ? c.T : cv::Vec3d(-(c.R.t() * c.T));
  const cv::Matx33d& M = left_to_right ? c.M2 : c.M1;
  const cv::Mat& D = left_to_right ? c.D2 : c.D1;
  const double span_px = M(0, 0) * cv::norm(T) * (1.0 / z_lo - 1.0 / z_hi);
  const int n = std::clamp(static_cast<int>(std::ceil(span_px)) + 1, 2, 4000);
  std::vector<cv::Point3d> pts;
  for (int i = 0; i < n; ++i) {
    const double inv_z = 1.0 / z_hi + (1.0 / z_lo - 1.0 / z_hi) * i / (n - 1);
    const cv::Vec3d X = R * (ray / inv_z) + T;
    if (X[2] > 1) pts.emplace_back(X[0], X[1], X[2]);
  }
  if (pts.size() < 2) return false;
  std::vector<cv::Point2d> proj;
  cv::projectPoints(pts, cv::Vec3d(0, 0, 0), cv::Vec3d(0, 0, 0), M, D, proj);
  // Top-left corners of the patch at each position; the search area covers them all, +-1 px.
  const cv::Point2d tl_from_centroid = cv::Point2d(patch.tl()) - quad.centroid_px;
  cv::Rect2d area;
  bool first = true;
  for (const auto& q : proj) {
    const cv::Rect2d r(q + tl_from_centroid, cv::Size2d(patch.size()));
    area = first ? r : (area | r);
    first = false;
  }
  const cv::Rect search = cv::Rect(cv::Point(static_cast<int>(std::floor(area.x)) - 1,
                                             static_cast<int>(std::floor(area.y)) - 1),
                                   cv::Point(static_cast<int>(std::ceil(area.br().x)) + 2,
                                             static_cast<int>(std::ceil(area.br().y)) + 2)) &
                          cv::Rect(0, 0, to.cols, to.rows);
  if (search.width < patch.width || search.height < patch.height) return false;
  cv::Mat ncc;
  cv::matchTemplate(to(search), from(patch), ncc, cv::TM_CCOEFF_NORMED);
  double best = -1;
  cv::Point best_at;
  for (const auto& q : proj) {
    const cv::Point2d tl = q + tl_from_centroid - cv::Point2d(search.tl());
    const int x0 = static_cast<int>(std::lround(tl.x)), y0 = static_cast<int>(std::lround(tl.y));
    for (int dy = -1; dy <= 1; ++dy)
      for (int dx = -1; dx <= 1; ++dx) {
        const int x = x0 + dx, y = y0 + dy;
        if (x < 0 || y < 0 || x >= ncc.cols || y >= ncc.rows) continue;
        const float v = ncc.at<float>(y, x);
        if (v > best) {
          best = v;
          best_at = {x, y};
        }
      }
  }
  if (!(best >= kRecoverMinNcc)) return false;
  offset = cv::Point2d(best_at + search.tl() - patch.tl());
  return true;
}

template <typename F>
void parallel(int n, int threads, F&& f) {
  if (threads > 1 && n > 1) {
    cv::parallel_for_(cv::Range(0, n), [&](const cv::Range& r) {
      for (int i = r.start; i < r.end; ++i) f(i);
    });
  } else {
    for (int i = 0; i < n; ++i) f(i);
  }
}

Result<cv::Mat> to_gray(const cv::Mat& img, const char* which) {
  if (img.empty()) return Error{std::string(which) + " image is empty"};
  if (img.depth() != CV_8U) {
    return Error{std::string(which) + " image must be 8-bit (CV_8UC1 or CV_8UC3)"};
  }
  if (img.channels() == 1) return img;
  cv::Mat g;
  if (img.channels() == 3) {
    cv::cvtColor(img, g, cv::COLOR_BGR2GRAY);
  } else if (img.channels() == 4) {
    cv::cvtColor(img, g, cv::COLOR_BGRA2GRAY);
  } else {
    return Error{std::string(which) + " image has " + std::to_string(img.channels()) +
                 " channels (expected 1 or 3)"};
  }
  return g;
}

// The four corners of one image carried into the other through `plane` (left camera frame):
// distorted pixels of the other camera. False when a ray misses the plane.
bool transfer_corners(const StereoCalibration& c, const Plane& plane,
                      const std::array<cv::Point2d, 4>& normalised, bool left_to_right,
                      std::array<cv::Point2d, 4>& out_px) {
  std::vector<cv::Point2d> px;
  if (!transfer_through_plane(c, plane, {normalised.begin(), normalised.end()}, left_to_right, px))
    return false;
  std::copy(px.begin(), px.end(), out_px.begin());
  return true;
}

// The median offset (right - left, pixels) of a pair's matched points.
cv::Point2d median_offset(const std::vector<cv::Point2d>& disp) {
  std::vector<double> dx, dy;
  for (const auto& d : disp) {
    dx.push_back(d.x);
    dy.push_back(d.y);
  }
  std::nth_element(dx.begin(), dx.begin() + dx.size() / 2, dx.end());
  std::nth_element(dy.begin(), dy.begin() + dy.size() / 2, dy.end());
  return cv::Point2d(dx[dx.size() / 2], dy[dy.size() / 2]);
}

// Corner correspondence: the cyclic shift s that best explains `offset`, left corner k pairing
// with right corner (k + s) % 4.
int corner_shift(const LabelQuad& l, const LabelQuad& r, const cv::Point2d& offset) {
  int shift = 0;
  double best = 1e300;
  for (int s = 0; s < 4; ++s) {
    double cost = 0;
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d e = l.corners_px[k] + offset - r.corners_px[(k + s) % 4];
      cost += e.dot(e);
    }
    if (cost < best) {
      best = cost;
      shift = s;
    }
  }
  return shift;
}

// Corner pairs (left and right normalised corners k) further than max_px from their epipolar
// lines.
int corners_off_epipolar(const StereoCalibration& c, const cv::Matx33d& F,
                         const std::array<cv::Point2d, 4>& left_norm,
                         const std::array<cv::Point2d, 4>& right_norm, double max_px) {
  int n = 0;
  for (int k = 0; k < 4; ++k)
    n += epipolar_error_px(F, normalised_to_px(c.M1, left_norm[k]),
                           normalised_to_px(c.M2, right_norm[k])) > max_px
             ? 1
             : 0;
  return n;
}

}  // namespace

struct Pipeline::Impl {
  StereoCalibration calib;
  PipelineOptions options;
  LabelDetector left_detector;
  LabelDetector right_detector;
  EdgeRefinerOptions edge_options;
  PhotometricRefinerOptions photo_options;
  // The left pixels' rays for the photometric refiner, kept across frames of the same size.
  std::unique_ptr<PixelRays> left_rays;
  cv::Mat blur_matched;     // the sharper image smoothed to the other's blur (kMatchBlurMinPx)
  cv::Mat left_unsmoothed;  // the left image as taken, when it was the one smoothed; else empty

  Impl(const StereoCalibration& c, const PipelineOptions& o)
      : calib(c),
        options(o),
        left_detector(o.detection, mser_regions(o.method), region_cuts(o.method)),
        right_detector(o.detection, mser_regions(o.method), region_cuts(o.method)) {}

  // The paper-faithful method has none of the fast method's stereo tests for a cut corner found
  // inside a region.
  static RegionCutCorners region_cuts(PipelineMethod m) {
    return m == PipelineMethod::fast ? RegionCutCorners::mark : RegionCutCorners::drop;
  }
  static MserRegions mser_regions(PipelineMethod m) {
    return m == PipelineMethod::paper ? MserRegions::both : MserRegions::bright;
  }

  PipelineResult run(const cv::Mat& left_in, const cv::Mat& right_in);
  // The outlines of both images refined at full resolution, in one parallel loop: `lq` and `rq`
  // in the detectors' order. `sides`: 1 the left image's only, 2 the right's only, 3 both.
  void refine(const cv::Mat& lg, const LabelDetections& ld, const cv::Mat& rg,
              const LabelDetections& rd, std::vector<RefinedQuad>& lq, std::vector<RefinedQuad>& rq,
              int sides = 3) const;
  RefinedQuad refine_one(const cv::Mat& gray, const LabelQuad& quad, bool left) const;
  // The fast method's stage 2: tracking for the outlines of four whole sides, SIFT for the rest.
  StereoMatches match_fast(const cv::Mat& lg, const cv::Mat& rg, const std::vector<RefinedQuad>& lq,
                           const std::vector<RefinedQuad>& rq) const;
  // SIFT features of each label crop, undistorted (fast method).
  void crop_features(const cv::Mat& lg, const cv::Mat& rg, const std::vector<LabelQuad>& lquads,
                     const std::vector<LabelQuad>& rquads, std::vector<LabelFeatures>& lf,
                     std::vector<LabelFeatures>& rf) const;
  // Reconstructs each pair (in parallel; `same_index_only`: only pairs of a left and a right
  // outline at the same index) and appends the poses that pass to `out`; returns how many did.
  // `left_fate[i]` becomes nullptr for each left outline i reported, the reason for one dropped.
  int reconstruct_pairs(const cv::Mat& lg, const cv::Mat& rg, const std::vector<RefinedQuad>& lq,
                        const std::vector<RefinedQuad>& rq, const std::vector<LabelPair>& pairs,
                        bool same_index_only, std::vector<LabelPose>& out, double& photo_ms,
                        std::vector<const char*>& left_fate) const;
  // The outline of a label found in image `from` only, looked for in image `to` (right when
  // `into_right`); false when no whole outline is there. `gone_in_to[i]`: found_in_to[i] was
  // shown to be no label's outline, and does not stand in the way.
  bool recover(const cv::Mat& from, const cv::Mat& to, const RefinedQuad& q, bool into_right,
               double z_lo, double z_hi, const std::vector<RefinedQuad>& found_in_to,
               const std::vector<char>& gone_in_to, RefinedQuad& out) const;
  bool reconstruct(const cv::Mat& lg, const cv::Mat& rg, const RefinedQuad& lq_in,
                   const RefinedQuad& rq, const LabelPair& pair, LabelPose& pose, double& refine_ms,
                   const char*& why) const;
};

void Pipeline::Impl::refine(const cv::Mat& lg, const LabelDetections& ld, const cv::Mat& rg,
                            const LabelDetections& rd, std::vector<RefinedQuad>& lq,
                            std::vector<RefinedQuad>& rq, int sides) const {
  static const LabelDetections none;
  const auto& lds = sides & 1 ? ld : none;
  const auto& rds = sides & 2 ? rd : none;
  const int nl = static_cast<int>(lds.quads.size());
  const int n = nl + static_cast<int>(rds.quads.size());
  if (sides & 1) lq.assign(ld.quads.size(), {});
  if (sides & 2) rq.assign(rd.quads.size(), {});
  // Both images in one loop, largest outlines first (the edge refiner's work grows with the
  // perimeter): a long outline started last keeps one worker busy while the other waits. Refined
  // one image after the other, the two workers waited 0.59 ms a pair at the end of the two
  // loops, 0.21-0.26 ms in this one (close geometry, seed 8; docs/performance.md, stop 27).
  auto quad_of = [&](int i) -> const LabelQuad& {
    return i < nl ? lds.quads[i] : rds.quads[i - nl];
  };
  std::vector<double> perimeter(n, 0.0);
  for (int i = 0; i < n; ++i) {
    const auto& c = quad_of(i).corners_px;
    for (int k = 0; k < 4; ++k) perimeter[i] += cv::norm(c[(k + 1) % 4] - c[k]);
  }
  std::vector<int> order(n);
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(),
                   [&](int a, int b) { return perimeter[a] > perimeter[b]; });
  parallel(n, options.threads, [&](int k) {
    const int i = order[k];
    (i < nl ? lq[i] : rq[i - nl]) = refine_one(i < nl ? lg : rg, quad_of(i), i < nl);
  });
}

RefinedQuad Pipeline::Impl::refine_one(const cv::Mat& gray, const LabelQuad& quad,
                                       bool left) const {
  const cv::Matx33d& M = left ? calib.M1 : calib.M2;
  const cv::Mat& D = left ? calib.D1 : calib.D2;
  const bool fast = options.method == PipelineMethod::fast;
  RefinedQuad r;
  r.quad = quad;
  bool have_normalised = false;
  if (fast && options.refine.edges) {
    QuadRefinement q = refine_quad_edges(gray, r.quad.corners_px, M, D, edge_options);
    int fitted_weak = 0;
    for (int k = 0; k < 4 && q.ok; ++k)
      fitted_weak += side_weak(q.edge_support, k, r.quad.cut_index);
    if (!q.ok || fitted_weak > kMaxWeakSidesPerImage) {
      if (QuadRefinement mended = refit_stray_corner(gray, r.quad, M, D, edge_options); mended.ok) {
        q = std::move(mended);
        fitted_weak = 0;
      }
    }
    if (q.ok && fitted_weak <= kMaxWeakSidesPerImage) {
      r.quad.corners_px = q.corners_px;
      r.normalised = q.corners_normalised;
      have_normalised = true;
      r.edge_support = q.edge_support;
      r.edge_gap = q.edge_gap;
      r.edge_blur_px = q.edge_blur_px;
    } else {
      // A disc in a dark square of print, a label's piece, a box's outline 10-20 px off the
      // label's: until 21 Dec 2026 such an outline went on with no weak side, as a whole one.
      // A fit with more weak sides than an occluder's corner makes is no better: a label hardly
      // brighter than its box shows three or four. Until 22 Dec 2026 such an outline was
      // dropped. Where the other image showed only the label's box, that box's outline was
      // then found again in this image, where no outline stood any more, and reported for the
      // label: 9-12 mm off on bench seeds 2 and 6.
      refine_corners_subpix(gray, r.quad, options.detection.corner_window_px);
      r.edges_fitted = false;
      r.edge_support = {0, 0, 0, 0};
      r.edge_gap = {1, 1, 1, 1};
    }
  } else {
    refine_corners_subpix(gray, r.quad, options.detection.corner_window_px);
  }
  // A cut corner shortens the two sides that meet there (side k runs from corner k to k+1).
  for (int k = 0; k < 4; ++k) r.weak_side[k] = side_weak(r.edge_support, k, r.quad.cut_index);
  if (!have_normalised) {
    std::vector<cv::Point2d> raw(r.quad.corners_px.begin(), r.quad.corners_px.end()), und;
    cv::undistortPoints(raw, und, M, D);
    for (int k = 0; k < 4; ++k) r.normalised[k] = und[k];
  }
  r.quad.centroid_px = cv::Point2d(0, 0);
  for (const auto& p : r.quad.corners_px) r.quad.centroid_px += 0.25 * p;
  r.ok = quad_inside(r.quad.corners_px, gray.size(), options.detection.border_margin_px);
  return r;
}

StereoMatches Pipeline::Impl::match_fast(const cv::Mat& lg, const cv::Mat& rg,
                                         const std::vector<RefinedQuad>& lq,
                                         const std::vector<RefinedQuad>& rq) const {
  std::vector<LabelQuad> lquads, rquads;
  for (const auto& q : lq) lquads.push_back(q.quad);
  for (const auto& q : rq) rquads.push_back(q.quad);
  StereoMatches sm;
  // Outlines of four whole sides are paired by tracking corners of their print, those with a
  // cut corner against those with one, the others against the others; the rest, and what
  // tracking leaves unpaired, by SIFT. An outline with a weak side may be another outline than
  // the label's (its box, a piece of it) or sit off the label: started from its centroid, tracks
  // still find the label's print and pair it, and such pairs, which SIFT did not make, gave
  // answers 3-10 mm off (bench seed 2).
  auto whole = [this](const RefinedQuad& q, bool cut) {
    if (!options.matching.track_corners || !q.edges_fitted || q.quad.cut_corner != cut)
      return false;
    for (int k = 0; k < 4; ++k)
      if (q.weak_side[k]) return false;
    return true;
  };
  // The outlines tracked of one image: their indices and their quads.
  auto pick_whole = [&whole](const std::vector<RefinedQuad>& qs, bool cut, std::vector<int>& index,
                             std::vector<LabelQuad>& quads) {
    for (int i = 0; i < static_cast<int>(qs.size()); ++i)
      if (whole(qs[i], cut)) {
        index.push_back(i);
        quads.push_back(qs[i].quad);
      }
  };
  // An occluder's corner taken for a chamfer lies at another depth than the label, so the
  // corner pairs as found are off their epipolar lines. Paired by SIFT, such an outline was
  // dropped in reconstruct() (two or more corner pairs off their lines): SIFT's plane, from fewer
  // matches, could not carry the outline onto consistent corners. The tracks' plane could, onto
  // the wrong outline, 6-10 mm off (bench seeds 1, 2, 6 and 9). An outline with a cut corner
  // whose corner pairs disagree so is left to SIFT, as before tracking took cut corners.
  const cv::Matx33d F = calib.fundamental();
  auto corners_agree = [&](const LabelPair& p) {
    std::vector<cv::Point2d> disp;
    for (const auto& m : p.matches) disp.push_back(m.right_px - m.left_px);
    if (disp.empty()) return false;
    const int shift = corner_shift(lq[p.left].quad, rq[p.right].quad, median_offset(disp));
    std::array<cv::Point2d, 4> right_norm{};
    for (int k = 0; k < 4; ++k) right_norm[k] = rq[p.right].normalised[(k + shift) % 4];
    return corners_off_epipolar(calib, F, lq[p.left].normalised, right_norm,
                                options.reconstruction.max_corner_transfer_px) < 2;
  };
  for (const bool cut : {false, true}) {
    std::vector<int> tl, tr;
    std::vector<LabelQuad> tlq, trq;
    pick_whole(lq, cut, tl, tlq);
    pick_whole(rq, cut, tr, trq);
    if (tlq.empty() || trq.empty()) continue;
    StereoMatches t = track_labels(lg, rg, tlq, trq, calib, options.matching, options.threads);
    for (auto& p : t.pairs) {
      p.left = tl[p.left];
      p.right = tr[p.right];
      if (cut && !corners_agree(p)) continue;
      sm.pairs.push_back(std::move(p));
    }
    sm.candidate_matches += t.candidate_matches;
    sm.epipolar_rejected += t.epipolar_rejected;
  }
  auto by_left = [](const LabelPair& a, const LabelPair& b) { return a.left < b.left; };
  std::sort(sm.pairs.begin(), sm.pairs.end(), by_left);
  // Left labels tracking did not pair go to SIFT.
  std::vector<char> lpaired(lquads.size(), 0);
  for (const auto& p : sm.pairs) lpaired[p.left] = 1;
  std::vector<int> unpaired;
  for (int i = 0; i < static_cast<int>(lquads.size()); ++i)
    if (!lpaired[i]) unpaired.push_back(i);
  if (!unpaired.empty()) {
    // Against every right label of their bands, paired by tracking or not, as SIFT alone
    // would: its ratio test weighs each match against the other candidates' features, and
    // fewer candidates let through matches it would refuse. A pair with a right label that
    // tracking took is dropped.
    std::vector<char> taken(rquads.size(), 0);
    for (const auto& p : sm.pairs) taken[p.right] = 1;
    std::vector<LabelQuad> sl, sr;
    for (int i : unpaired) sl.push_back(lquads[i]);
    const std::vector<int> cand = band_candidates(sl, rquads, calib, options.matching);
    for (int j : cand) sr.push_back(rquads[j]);
    std::vector<LabelFeatures> lf, rf;
    crop_features(lg, rg, sl, sr, lf, rf);
    StereoMatches more =
        match_labels(sl, lf, sr, rf, calib, options.matching, false, options.threads);
    sm.candidate_matches += more.candidate_matches;
    sm.epipolar_rejected += more.epipolar_rejected;
    for (auto& p : more.pairs) {
      p.left = unpaired[p.left];
      p.right = cand[p.right];
      if (!taken[p.right]) sm.pairs.push_back(std::move(p));
    }
    std::sort(sm.pairs.begin(), sm.pairs.end(), by_left);
  }
  return sm;
}

void Pipeline::Impl::crop_features(const cv::Mat& lg, const cv::Mat& rg,
                                   const std::vector<LabelQuad>& lquads,
                                   const std::vector<LabelQuad>& rquads,
                                   std::vector<LabelFeatures>& lf,
                                   std::vector<LabelFeatures>& rf) const {
  lf.assign(lquads.size(), {});
  rf.assign(rquads.size(), {});
  const int nl = static_cast<int>(lquads.size());
  parallel(nl + static_cast<int>(rquads.size()), options.threads, [&](int i) {
    if (i < nl) {
      lf[i] = extract_label_features(lg, lquads[i], options.matching);
      undistort_features(lf[i], calib.M1, calib.D1);
    } else {
      rf[i - nl] = extract_label_features(rg, rquads[i - nl], options.matching);
      undistort_features(rf[i - nl], calib.M2, calib.D2);
    }
  });
}

int Pipeline::Impl::reconstruct_pairs(const cv::Mat& lg, const cv::Mat& rg,
                                      const std::vector<RefinedQuad>& lq,
                                      const std::vector<RefinedQuad>& rq,
                                      const std::vector<LabelPair>& pairs, bool same_index_only,
                                      std::vector<LabelPose>& out, double& photo_ms,
                                      std::vector<const char*>& left_fate) const {
  const int np = static_cast<int>(pairs.size());
  std::vector<LabelPose> poses(np);
  std::vector<char> ok(np, 0);
  std::vector<double> refine_ms(np, 0.0);
  std::vector<const char*> why(np, nullptr);
  parallel(np, options.threads, [&](int i) {
    const LabelPair& p = pairs[i];
    if (same_index_only && p.left != p.right) return;
    ok[i] = reconstruct(lg, rg, lq[p.left], rq[p.right], p, poses[i], refine_ms[i], why[i]) ? 1 : 0;
  });
  int n = 0;
  for (int i = 0; i < np; ++i) {
    photo_ms += refine_ms[i];
    if (!ok[i] && left_fate[pairs[i].left] != nullptr) {
      left_fate[pairs[i].left] = why[i] != nullptr ? why[i] : "dropped in reconstruction";
    }
    if (!ok[i]) continue;
    left_fate[pairs[i].left] = nullptr;
    out.push_back(poses[i]);
    ++n;
  }
  return n;
}

bool Pipeline::Impl::recover(const cv::Mat& from, const cv::Mat& to, const RefinedQuad& q,
                             bool into_right, double z_lo, double z_hi,
                             const std::vector<RefinedQuad>& found_in_to,
                             const std::vector<char>& gone_in_to, RefinedQuad& out) const {
  std::vector<cv::Point2d> c_raw{q.quad.centroid_px}, c_norm;
  cv::undistortPoints(c_raw, c_norm, into_right ? calib.M1 : calib.M2,
                      into_right ? calib.D1 : calib.D2);
  cv::Point2d offset;
  if (!search_epipolar(from, to, q.quad, c_norm[0], calib, into_right, z_lo, z_hi, offset))
    return false;
  // Where the detector did find an outline in `to`, it was no detection miss: the pair failed
  // matching for other reasons.
  const cv::Point2d at = q.quad.centroid_px + offset;
  for (size_t i = 0; i < found_in_to.size(); ++i) {
    if (!gone_in_to[i] && cv::norm(found_in_to[i].quad.centroid_px - at) <
                              0.25 * std::sqrt(std::max(q.quad.area_px, 1.0)))
      return false;
  }
  std::array<cv::Point2d, 4> guess{};
  for (int k = 0; k < 4; ++k) guess[k] = q.quad.corners_px[k] + offset;
  const QuadRefinement r = refine_quad_edges(to, guess, into_right ? calib.M2 : calib.M1,
                                             into_right ? calib.D2 : calib.D1, edge_options);
  if (!r.ok || !quad_inside(r.corners_px, to.size(), options.detection.border_margin_px))
    return false;
  if (!sides_whole(r.edge_support, q.quad.cut_index, kRecoverSideSupport)) return false;
  out = RefinedQuad{};
  out.quad = q.quad;
  out.quad.corners_px = r.corners_px;
  out.normalised = r.corners_normalised;
  out.edge_blur_px = r.edge_blur_px;
  out.quad.centroid_px = cv::Point2d(0, 0);
  for (const auto& p : out.quad.corners_px) out.quad.centroid_px += 0.25 * p;
  std::vector<cv::Point2f> poly(out.quad.corners_px.begin(), out.quad.corners_px.end());
  out.quad.area_px = cv::contourArea(poly);
  const double ratio = out.quad.area_px / std::max(1.0, q.quad.area_px);
  if (!(ratio <= kRecoverAreaRatio && ratio >= 1.0 / kRecoverAreaRatio)) return false;
  out.ok = true;
  return true;
}

bool Pipeline::Impl::reconstruct(const cv::Mat& lg, const cv::Mat& rg, const RefinedQuad& lq_in,
                                 const RefinedQuad& rq, const LabelPair& pair, LabelPose& pose,
                                 double& refine_ms, const char*& why) const {
  const auto& o = options;
  auto reject = [&why](const char* reason) {
    why = reason;
    return false;
  };
  RefinedQuad lq = lq_in;  // its corners may be re-found below
  const bool fast = o.method == PipelineMethod::fast;
  std::vector<cv::Vec3d> pts;
  pts.reserve(pair.matches.size());
  std::vector<cv::Point2d> disp;
  for (const auto& m : pair.matches) {
    cv::Vec3d X;
    if (triangulate_midpoint(calib, m.left, m.right, X)) {
      pts.push_back(X);
      disp.push_back(m.right_px - m.left_px);
    }
  }
  if (static_cast<int>(pts.size()) < o.reconstruction.min_plane_points)
    return reject("fewer matched features than a plane needs");
  std::vector<double> zs;
  for (const auto& p : pts) zs.push_back(p[2]);
  std::nth_element(zs.begin(), zs.begin() + zs.size() / 2, zs.end());
  const double z_med = zs[zs.size() / 2];
  // A cut corner found inside a box's region, where the rig cannot tell a box over the label's
  // corner from a chamfer (see below): dropped before the work that follows.
  const bool cut_unconfirmed = lq_in.quad.cut_unconfirmed || rq.quad.cut_unconfirmed;
  if (fast && cut_unconfirmed && !occluder_resolved(calib, z_med))
    return reject(kCutCornerUnresolved);
  const double thr = std::max(
      0.5, o.reconstruction.plane_inlier_sigma * depth_sigma_mm(calib, z_med, kFeatureSigmaPx));
  const PlaneFit feature_fit = fit_plane_robust(pts, thr, o.reconstruction.ransac_iterations);
  if (!feature_fit.ok || feature_fit.inliers < o.reconstruction.min_plane_points)
    return reject("no plane through the matched features");
  Plane plane = feature_fit.plane;
  std::vector<cv::Vec3d> inliers;
  for (const auto& p : pts) {
    if (std::abs(plane.distance(p)) < thr) inliers.push_back(p);
  }

  // Corner correspondence: the cyclic shift that best explains the features' median offset.
  const int shift = corner_shift(lq.quad, rq.quad, median_offset(disp));
  std::array<cv::Point2d, 4> right_px{}, right_norm{};
  double right_blur = rq.edge_blur_px;  // of the right outline as it stands
  std::array<bool, 4> right_weak{};     // right side k pairs with left side k
  std::array<double, 4> right_support{}, right_gap{};
  for (int k = 0; k < 4; ++k) {
    right_support[k] = rq.edge_support[(k + shift) % 4];
    right_gap[k] = rq.edge_gap[(k + shift) % 4];
    right_px[k] = rq.quad.corners_px[(k + shift) % 4];
    right_norm[k] = rq.normalised[(k + shift) % 4];
    right_weak[k] = rq.weak_side[(k + shift) % 4];
  }

  if (fast) {
    // A label cut by an occluding box has a corner on the occluder's outline, which lies at
    // another depth: that corner pair breaks the epipolar constraint, the four triangulated
    // corners stop being a planar rectangle, or they leave the feature plane.
    const cv::Matx33d F = calib.fundamental();
    // Corner pairs (left and right normalised corners k) off their epipolar lines.
    auto count_bad = [&](const std::array<cv::Point2d, 4>& left_norm,
                         const std::array<cv::Point2d, 4>& right_normalised) {
      return corners_off_epipolar(calib, F, left_norm, right_normalised,
                                  o.reconstruction.max_corner_transfer_px);
    };
    // An outline found again in the other image must come out whole: inside it, every side at
    // kTransferredSideSupport. Where both images' detectors cut the same corner, the chamfer
    // shortens the two sides that lead to it; the detector takes a chamfer of up to
    // cut_corner_max_fraction of the shorter side, so the rest, at least 1 - that share of
    // each side, must be edge at kTransferredSideSupport. An occluder's corner taken for a
    // chamfer left one of them nearly bare (0.1 on bench seeds 3 and 5), real chamfers 0.4 or
    // more.
    const bool cut_in_both = lq_in.quad.cut_corner && rq.quad.cut_corner &&
                             (rq.quad.cut_index - shift + 4) % 4 == lq_in.quad.cut_index;
    const int cut_both = cut_in_both ? lq_in.quad.cut_index : -1;
    const double cut_side_support =
        kTransferredSideSupport * (1.0 - o.detection.cut_corner_max_fraction);
    auto whole_outline = [&](const QuadRefinement& q, cv::Size size) {
      if (!q.ok || !quad_inside(q.corners_px, size, o.detection.border_margin_px)) return false;
      for (int k = 0; k < 4; ++k)
        if (q.edge_support[k] <
            (side_at_cut(k, cut_both) ? cut_side_support : kTransferredSideSupport))
          return false;
      return true;
    };
    // Where an outline is carried over from the other image through the plane, the edge refiner
    // searches a narrow band around it.
    EdgeRefinerOptions narrow = edge_options;
    narrow.search_px = std::min(narrow.search_px, kTransferredBandPx);
    // The plane of the four corner pairs as the detector found them. At 1.5 m with a 50 mm
    // baseline the feature plane of a small label rests on a few matches with some 13 mm of
    // depth noise each: carried through it, an outline can land several pixels or more from the
    // edges, beyond the band. Four corners 0.15 px sharp pin the plane better, unless one of the
    // sides is wrong: they are the second way across, not the first.
    PlaneFit corners_as_found;
    {
      std::vector<cv::Vec3d> X4;
      for (int k = 0; k < 4; ++k) {
        cv::Vec3d X;
        if (triangulate_midpoint(calib, lq.normalised[k], right_norm[k], X)) X4.push_back(X);
      }
      if (X4.size() == 4) corners_as_found = fit_plane_lsq(X4, {});
    }
    // The outline in one image found again from the other's: carried through the feature plane,
    // then through the corners' plane, and fitted there with `band`; true when it comes out
    // whole. The first whole outline that also keeps the corner pairs on their epipolar lines
    // (`on_lines`: fewer than two off, with the other image's outline as it stands), else the
    // first whole one: an edge within the band can make a whole outline of the wrong sides, and
    // the other plane may carry the outline onto the right ones.
    auto refind = [&](bool into_right, const std::array<cv::Point2d, 4>& from_normalised,
                      const EdgeRefinerOptions& band, QuadRefinement& q, bool& on_lines) {
      const cv::Mat& img = into_right ? rg : lg;
      bool whole = false;
      for (const Plane* via : {&plane, corners_as_found.ok ? &corners_as_found.plane : nullptr}) {
        std::array<cv::Point2d, 4> guess{};
        if (via == nullptr || !transfer_corners(calib, *via, from_normalised, into_right, guess))
          continue;
        const QuadRefinement t = refine_quad_edges(img, guess, into_right ? calib.M2 : calib.M1,
                                                   into_right ? calib.D2 : calib.D1, band);
        if (!whole_outline(t, img.size())) continue;
        on_lines = count_bad(into_right ? lq.normalised : t.corners_normalised,
                             into_right ? t.corners_normalised : right_norm) < 2;
        if (!whole || on_lines) q = t;
        if (on_lines) return true;
        whole = true;
      }
      return whole;
    };
    // Two or more inconsistent corner pairs: the outline found in one image is not the one found
    // in the other (the label in one, its box or a piece of it in the other), or one image's edge
    // fit took another edge for a side (print by the outline). Carry each outline through the
    // feature plane into the other image and look for it there with the edge refiner; keep
    // whichever pairing becomes consistent. The full search band first (a box's outline is far
    // from its label's), then the narrow band (another edge close by pulls a full-band fit).
    // An outline found again replaces the one it was found for: corners, rays and edge blur.
    auto take_right = [&](const QuadRefinement& q) {
      right_px = q.corners_px;
      right_norm = q.corners_normalised;
      right_blur = q.edge_blur_px;
    };
    auto take_left = [&](const QuadRefinement& q) {
      lq.quad.corners_px = q.corners_px;
      lq.normalised = q.corners_normalised;
      lq.edge_blur_px = q.edge_blur_px;
    };
    auto mend_inconsistent = [&]() {
      if (count_bad(lq.normalised, right_norm) < 2 || !o.refine.edges) return;
      const std::array<const EdgeRefinerOptions*, 2> bands{&edge_options, &narrow};
      for (const EdgeRefinerOptions* band : bands) {
        QuadRefinement q;
        bool on_lines = false;
        if (refind(true, lq.normalised, *band, q, on_lines) && on_lines) {
          take_right(q);
          return;
        }
        if (refind(false, right_norm, *band, q, on_lines) && on_lines) {
          take_left(q);
          lq.quad.cut_corner = rq.quad.cut_corner;
          return;
        }
      }
    };
    // Weak sides, as first found (an outline found again keeps its flags). The same side weak in
    // both images has something over it in both views, unless both images agree it is there
    // (kMaxEdgeGap); it is then found again as below. An outline without four fitted edges is
    // found again from the other image's; the same-side test needs both images' sides. Both
    // tests come before any outline is found again: that work would not change them.
    if (!lq.edges_fitted && !rq.edges_fitted)
      return reject("its outline has four straight edges in neither image");
    for (int k = 0; k < 4; ++k)
      if (lq.edges_fitted && rq.edges_fitted && lq.weak_side[k] && right_weak[k] &&
          (std::min(lq.edge_support[k], right_support[k]) < kTransferredSideSupport ||
           std::max(lq.edge_gap[k], right_gap[k]) > kMaxEdgeGap))
        return reject("the same side weak in both images");
    mend_inconsistent();
    // A side weak in one image only: that image's outline is found again, starting from the other
    // image's carried through the plane, and must come out whole; an occluder keeps it weak.
    const bool left_weak = std::count(lq.weak_side.begin(), lq.weak_side.end(), true) > 0;
    const bool right_weak_any = std::count(right_weak.begin(), right_weak.end(), true) > 0;
    if (left_weak || right_weak_any) {
      QuadRefinement q;
      bool on_lines = false;  // not asked here: mend_inconsistent() below mends what is off
      // The faint pass (kFaintEdgeGradient) starts only from an outline without a cut corner. A
      // box over a label's corner is taken for a chamfer; carried over, such an outline came out
      // whole at the lower floor along the box's texture, and the partly hidden label was
      // reported: 2 on bench seeds 1-9 at the paper geometry, for no label gained.
      EdgeRefinerOptions faint = narrow;
      faint.min_gradient = std::min(narrow.min_gradient, kFaintEdgeGradient);
      faint.support_px = std::max(narrow.support_px, kFaintEdgeSupportPx);
      auto found_again = [&](bool into_right) {
        const auto& from_normalised = into_right ? lq.normalised : right_norm;
        const bool from_cut = into_right ? lq.quad.cut_corner : rq.quad.cut_corner;
        return refind(into_right, from_normalised, narrow, q, on_lines) ||
               (!from_cut && refind(into_right, from_normalised, faint, q, on_lines));
      };
      if (right_weak_any) {
        if (!found_again(true))
          return reject("its right outline, found again from the left, is not whole");
        take_right(q);
      }
      if (left_weak) {
        if (!found_again(false))
          return reject("its left outline, found again from the right, is not whole");
        take_left(q);
      }
      // A side found again can move a corner off its epipolar line (the other image's outline
      // off by a pixel there too): mended as above.
      mend_inconsistent();
    }
    // One inconsistent pair is usually one corner badly localised in one image (weak edge, print
    // near the corner); two or more mean the outline is not the label's (occlusion).
    std::vector<cv::Vec3d> Xc;
    std::vector<cv::Point2d> Xc_left;  // the left normalised corner of each Xc
    int bad = 0;
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d l_px = normalised_to_px(calib.M1, lq.normalised[k]);
      const cv::Point2d r_px = normalised_to_px(calib.M2, right_norm[k]);
      if (epipolar_error_px(F, l_px, r_px) > o.reconstruction.max_corner_transfer_px) {
        ++bad;
        continue;
      }
      cv::Vec3d X;
      if (!triangulate_midpoint(calib, lq.normalised[k], right_norm[k], X))
        return reject("a corner pair does not triangulate");
      Xc.push_back(X);
      Xc_left.push_back(lq.normalised[k]);
    }
    if (bad >= 2 && kRejectInconsistentCorners)
      return reject("two or more corner pairs off their epipolar lines");
    cv::Vec3d cc(0, 0, 0);
    for (const auto& X : Xc) cc += X * (1.0 / static_cast<double>(Xc.size()));
    // The four corners' own plane: fitted once here; Xc is only ever cleared after this, so
    // wherever it still holds four corners below, this is their plane.
    PlaneFit corner_fit;
    if (Xc.size() == 4) {
      corner_fit = fit_plane_lsq(Xc, {});
      const double corner_sigma = depth_sigma_mm(calib, z_med, kCornerSigmaPx);
      // Right angles, as far as the corners' depth noise lets them show: each side turns through
      // about sigma / length for each of its two ends, so the angle at corner k moves with the
      // depth errors of three corners (k and both neighbours): variance 2 sigma^2 (1/l0^2 +
      // 1/l1^2). On a small label far away that is more than kMaxCornerCos allows. (Counting
      // corner k alone, as until 2e4ed4d, refused small far labels whose corners were within
      // their noise: 4 of 490 paper-geometry labels on bench seeds 2 and 3.)
      bool square = true;
      // A cut-off corner is where the lines of two sides meet beyond what is seen of them: no
      // observed point, and extrapolated, so its angle is allowed twice the noise.
      const int cut = lq.quad.cut_corner ? lq.quad.cut_index : -1;
      for (int k = 0; k < 4; ++k) {
        const cv::Vec3d e1 = Xc[(k + 1) % 4] - Xc[k], e0 = Xc[(k + 3) % 4] - Xc[k];
        const double l1 = cv::norm(e1), l0 = cv::norm(e0);
        const double cos_k = std::abs(e1.dot(e0)) / (l1 * l0 + 1e-12);
        const double noise_rad = (k == cut ? 2.0 : 1.0) * o.reconstruction.plane_inlier_sigma *
                                 corner_sigma *
                                 std::sqrt(2.0 / (l1 * l1 + 1e-12) + 2.0 / (l0 * l0 + 1e-12));
        const double allowed =
            std::max(kMaxCornerCos, std::sin(std::min(noise_rad, kMaxAngleNoise)));
        if (cos_k > allowed) square = false;
      }
      if (kRejectInconsistentCorners &&
          (!corner_fit.ok ||
           corner_fit.rms_mm > o.reconstruction.plane_inlier_sigma * corner_sigma || !square)) {
        return reject("its four stereo corners are not a planar right-angled outline");
      }
      if (!corner_fit.ok ||
          corner_fit.rms_mm > o.reconstruction.plane_inlier_sigma * corner_sigma || !square) {
        Xc.clear();  // inconsistent corners: the feature plane alone
        Xc_left.clear();
      }
    }
    if (Xc.size() == 4 && std::abs(plane.distance(cc)) > thr) {
      // Four consistent corners of a right-angled planar outline, and a feature plane elsewhere:
      // the features matched repeated print. The corners' plane decides which features count.
      if (corner_fit.ok) {
        plane = corner_fit.plane;
        inliers.clear();
        for (const auto& p : pts) {
          if (std::abs(plane.distance(p)) < thr) inliers.push_back(p);
        }
      }
    } else if (!Xc.empty() && std::abs(plane.distance(cc)) > thr) {
      Xc.clear();
      Xc_left.clear();
    }
    if (o.reconstruction.corner_weight > 0) {
      std::vector<cv::Vec3d> all = inliers;
      std::vector<double> w(all.size(), 1.0);
      for (const auto& X : Xc) {
        all.push_back(X);
        w.push_back(o.reconstruction.corner_weight);
      }
      const PlaneFit combined = fit_plane_lsq(all, w);
      if (combined.ok) plane = combined.plane;
    }
    // The label's corners, where the left and right outlines agree, pin the plane at four points:
    // a plane that puts them elsewhere along their rays than their triangulation is wrong.
    const double corner_depth_sigma = depth_sigma_mm(calib, z_med, kCornerSigmaPx);
    // Measured along each corner's ray: a plane seen edge-on passes near every corner and still
    // puts the label's corners far away.
    auto agrees_with_corners = [&](const Plane& p) {
      if (Xc.size() < 3 || Xc.size() != Xc_left.size()) return true;
      int far = 0;
      for (size_t k = 0; k < Xc.size(); ++k) {
        cv::Vec3d P;
        if (!ray_plane(p, Xc_left[k], P)) return false;
        far += cv::norm(P - Xc[k]) > kCornerAgreementSigmas * corner_depth_sigma + 0.5 ? 1 : 0;
      }
      return far < 2;
    };
    if (o.refine.photometric) {
      const auto t = Clock::now();
      // The refinement may not leave the stereo corners: when it does, it converged elsewhere.
      auto refine_from = [&](const Plane& start, Plane& refined) {
        const PlaneRefinement pr = refine_plane_photometric(
            lg, rg, calib, lq.quad.corners_px, PlaneInLeft{start.normal, start.offset_mm},
            photo_options, left_rays.get(), OutlineBlur{lq.edge_blur_px, right_blur});
        if (!pr.ok) return false;
        Plane p;
        p.normal = pr.plane.normal;
        p.offset_mm = pr.plane.distance_mm;
        if (!agrees_with_corners(p)) return false;
        refined = p;
        return true;
      };
      // Far away, the depth noise of a few dozen features can tilt their plane so far that the
      // alignment started from it runs off (depth or normal change over its limits) or ends away
      // from the corners. The four consistent stereo corners are a plane of their own.
      Plane refined;
      const bool aligned = refine_from(plane, refined) || (Xc.size() == 4 && corner_fit.ok &&
                                                           refine_from(corner_fit.plane, refined));
      refine_ms += ms_since(t);
      // Thousands of pixels decide a plane here, against a dozen features and four corners: where
      // the two images align on no plane near either, the pair is not one label seen twice (an
      // outline on another edge in one image, something in front). Until 24 Dec 2026 such a pair
      // went out on the plane it had: bench seed 8010, label 8, its right outline 10 px off on
      // another edge, 65.7 mm off.
      if (!aligned) return reject("the two images align on no plane near its features or corners");
      plane = refined;
    }
    if (!agrees_with_corners(plane))
      return reject("the plane puts its stereo corners elsewhere along their rays");
  }

  // A cut corner found inside a box's region may be a box over the label's corner. Its edge then
  // stands in for one of the three edges there (the chamfer, or a side leading to it): reported
  // only where the rig resolves such a box at the label's depth (its features' median depth, as
  // above) and the other image shows all three edges where the label's plane puts them.
  if (fast && cut_unconfirmed) {
    for (const bool left : {true, false}) {
      const LabelQuad& q = left ? lq_in.quad : rq.quad;
      if (!q.cut_unconfirmed) continue;
      for (const auto& edge : edges_at_cut(q)) {
        const EdgeOnPlane e = check_edge_on_plane(left ? lg : rg, left ? rg : lg, calib, left, edge,
                                                  q.centroid_px, plane);
        if (!e.found || std::abs(e.offset_px) > kMaxCutEdgeOffsetPx)
          return reject(kCutCornerOffPlane);
      }
    }
  }
  // A box whose label is hidden (by another box, or turned away) can pass every test above: its
  // cardboard is brighter than the bin and textured enough for SIFT. A label carries print.
  if (fast && print_spread(lg, lq.quad.corners_px) < o.reconstruction.min_print_spread)
    return reject("too little print: a box, not a label");
  // Something in front of part of the label: the outline tests above may not see it once they
  // accept weak sides, but the two images disagree where it is.
  if (fast) {
    const OcclusionCheck oc = check_occlusion(lg, rg, calib, lq.quad.corners_px, plane,
                                              kDisagreeingGrey, 2.0, left_rays.get());
    if (oc.ok && oc.worst > kMaxDisagreeingShare)
      return reject("the two images disagree inside it (occlusion check)");
    if (oc.ok && oc.outline_disagreeing >= kMinOutlineDisagreeing)
      return reject("the two images disagree along its outline (occlusion check)");
  }
  std::array<int, 4> order{};
  // Where the left image was smoothed to the right's blur, the outline that passed the tests is
  // fitted once more on the image as taken: the blur moves each side out by how much print lies
  // just inside it, which differs side to side and moved the centroid (bench seeds 1-4, blur 0.5
  // and 1.2 px: mean centroid error 0.101 mm with the smoothed image's corners, 0.068 mm with
  // these; close geometry). Kept only where every side comes out whole and near.
  if (!left_unsmoothed.empty() && lq.edges_fitted) {
    QuadRefinement q =
        refine_quad_edges(left_unsmoothed, lq.quad.corners_px, calib.M1, calib.D1, edge_options);
    bool good = q.ok && sides_whole(q.edge_support, lq.quad.cut_index);
    for (int k = 0; k < 4 && good; ++k)
      good = cv::norm(q.corners_px[k] - lq.quad.corners_px[k]) < 1.0;
    if (good) {
      lq.quad.corners_px = q.corners_px;
      lq.normalised = q.corners_normalised;
    }
  }
  if (!pose_from_plane(plane, lq.normalised, pose, order)) return reject("no pose from the plane");
  for (int k = 0; k < 4; ++k) {
    pose.corners_left_px[k] = lq.quad.corners_px[order[k]];
    pose.corners_right_px[k] = right_px[order[k]];
  }
  pose.matches = static_cast<int>(pair.matches.size());
  double ss = 0;
  for (const auto& p : inliers) ss += plane.distance(p) * plane.distance(p);
  pose.plane_rms_mm = inliers.empty() ? 0 : std::sqrt(ss / static_cast<double>(inliers.size()));
  pose.cut_corner = lq.quad.cut_corner || rq.quad.cut_corner;
  return true;
}

PipelineResult Pipeline::Impl::run(const cv::Mat& left_in, const cv::Mat& right_in) {
  const auto t_total = Clock::now();
  PipelineResult res;
  auto lg_r = to_gray(left_in, "left");
  if (!lg_r) {
    res.message = lg_r.error();
    return res;
  }
  auto rg_r = to_gray(right_in, "right");
  if (!rg_r) {
    res.message = rg_r.error();
    return res;
  }
  // Headers only: one of the two may become the smoothed image after refinement.
  cv::Mat lg = *lg_r;
  cv::Mat rg = *rg_r;
  if (lg.size() != rg.size()) {
    res.message = "left image is " + std::to_string(lg.cols) + "x" + std::to_string(lg.rows) +
                  " but right image is " + std::to_string(rg.cols) + "x" + std::to_string(rg.rows);
    return res;
  }
  if (auto st = check_image_size(calib, lg.cols, lg.rows); !st) {
    res.message = st.error();
    return res;
  }
  const bool fast = options.method == PipelineMethod::fast;
  if (options.refine.photometric && (!left_rays || left_rays->image_size() != lg.size()))
    left_rays = std::make_unique<PixelRays>(calib.M1, calib.D1, lg.size());

  // Stage 1: detection (both images in parallel) and full-resolution corner refinement.
  auto t = Clock::now();
  LabelDetections ld, rd;
  parallel(2, options.threads, [&](int i) {
    if (i == 0) {
      ld = left_detector.detect(lg);
    } else {
      rd = right_detector.detect(rg);
    }
  });
  res.timing.detect_ms = ms_since(t);
  t = Clock::now();
  std::vector<RefinedQuad> lq_all, rq_all;
  refine(lg, ld, rg, rd, lq_all, rq_all);
  left_unsmoothed = cv::Mat();
  res.left_blur_px = median_edge_blur(lq_all);
  res.right_blur_px = median_edge_blur(rq_all);
  if (fast && options.refine.edges && res.left_blur_px > 0 && res.right_blur_px > 0) {
    const bool left_sharper = res.left_blur_px < res.right_blur_px;
    const double a = std::min(res.left_blur_px, res.right_blur_px);
    const double b = std::max(res.left_blur_px, res.right_blur_px);
    const double lacking = std::sqrt(b * b - a * a);
    if (lacking > kMatchBlurMinPx) {
      if (left_sharper) left_unsmoothed = lg;
      cv::GaussianBlur(left_sharper ? lg : rg, blur_matched, cv::Size(0, 0), lacking);
      (left_sharper ? lg : rg) = blur_matched;
      refine(lg, ld, rg, rd, lq_all, rq_all, left_sharper ? 1 : 2);
      res.blur_matched = true;
    }
  }
  std::vector<RefinedQuad> lq, rq;
  for (auto& q : lq_all) {
    if (q.ok) {
      lq.push_back(std::move(q));
    } else {
      res.dropped.push_back({q.quad.centroid_px,
                             "its outline refined to within border_margin_px of the image border"});
    }
  }
  for (auto& q : rq_all) {
    if (q.ok) rq.push_back(std::move(q));
  }
  res.timing.refine_ms = ms_since(t);
  res.left_candidates = static_cast<int>(lq.size());
  res.right_candidates = static_cast<int>(rq.size());

  // Stage 2: features on the label areas and matching.
  t = Clock::now();
  StereoMatches sm;
  if (fast) {
    sm = match_fast(lg, rg, lq, rq);
  } else {
    std::vector<LabelQuad> lquads, rquads;
    for (const auto& q : lq) lquads.push_back(q.quad);
    for (const auto& q : rq) rquads.push_back(q.quad);
    std::vector<LabelFeatures> lf, rf;
    parallel(2, options.threads, [&](int i) {
      if (i == 0) {
        lf = extract_features_whole_image(lg, lquads, options.matching);
      } else {
        rf = extract_features_whole_image(rg, rquads, options.matching);
      }
    });
    for (auto& f : lf) undistort_features(f, calib.M1, calib.D1);
    for (auto& f : rf) undistort_features(f, calib.M2, calib.D2);
    sm = match_labels(lquads, lf, rquads, rf, calib, options.matching, true, options.threads);
  }
  res.timing.match_ms = ms_since(t);

  // Stages 3 and 4: plane and pose per label pair.
  t = Clock::now();
  double photo_ms = 0;
  std::vector<const char*> fate(lq.size(), "no right outline shares enough feature matches");
  reconstruct_pairs(lg, rg, lq, rq, sm.pairs, false, res.labels, photo_ms, fate);
  const int np = static_cast<int>(sm.pairs.size());
  // Labels found in one image only, looked for in the other along their epipolar lines; what is
  // found there is matched and reconstructed like any pair.
  if (fast && options.refine.edges) {
    std::vector<char> lpaired(lq.size(), 0), rpaired(rq.size(), 0);
    for (const auto& p : sm.pairs) lpaired[p.left] = rpaired[p.right] = 1;
    // A pair dropped for a cut corner found inside a box: that outline is no label's, and the
    // other image's is looked for as one found there only (it was, before that outline was kept).
    std::vector<char> l_gone(lq.size(), 0), r_gone(rq.size(), 0);
    for (const auto& p : sm.pairs) {
      if (fate[p.left] != kCutCornerOffPlane && fate[p.left] != kCutCornerUnresolved) continue;
      const bool l_cut = lq[p.left].quad.cut_unconfirmed, r_cut = rq[p.right].quad.cut_unconfirmed;
      if (l_cut == r_cut) continue;
      if (l_cut) {
        l_gone[p.left] = 1;
        rpaired[p.right] = 0;
      } else {
        r_gone[p.right] = 1;
        lpaired[p.left] = 0;
      }
    }
    double z_lo = kRecoverMinDepthMm, z_hi = kRecoverMaxDepthMm;
    if (!res.labels.empty()) {
      z_lo = 1e300;
      z_hi = 0;
      for (const auto& l : res.labels) {
        z_lo = std::min(z_lo, l.centroid_mm[2]);
        z_hi = std::max(z_hi, l.centroid_mm[2]);
      }
      z_lo *= 1 - kRecoverDepthMargin;
      z_hi *= 1 + kRecoverDepthMargin;
    }
    struct Job {
      bool into_right;
      int index;
    };
    std::vector<Job> jobs;
    for (size_t i = 0; i < lq.size(); ++i)
      if (!lpaired[i]) jobs.push_back({true, static_cast<int>(i)});
    for (size_t j = 0; j < rq.size(); ++j)
      if (!rpaired[j]) jobs.push_back({false, static_cast<int>(j)});
    std::vector<RefinedQuad> found(jobs.size());
    std::vector<char> found_ok(jobs.size(), 0);
    // A cut corner seen in one image only may as well be a box over the label's corner, which
    // the second image is needed to tell: such an outline is looked for only where the rig
    // resolves a box 60 mm closer over the whole depth searched (row 3e), and the pair then
    // goes on with its chamfer to be checked there. Until 25 Dec 2026 it was never looked for:
    // at the close geometry, bench scenes 2013 / 7, 3006 / 0 and 6006 / 10 were lost so, each
    // with its cut corner found in the right image only.
    const bool cut_resolved = occluder_resolved(calib, z_hi);
    parallel(static_cast<int>(jobs.size()), options.threads, [&](int k) {
      const Job& job = jobs[k];
      const RefinedQuad& q = job.into_right ? lq[job.index] : rq[job.index];
      // Only an outline without a weak side, and with a cut corner only where cut_resolved.
      if ((q.quad.cut_corner && !cut_resolved) ||
          std::count(q.weak_side.begin(), q.weak_side.end(), true) > 0) {
        if (job.into_right)
          fate[job.index] = "in the left image only, with a cut corner or a weak side";
        return;
      }
      RefinedQuad r;
      if (!recover(job.into_right ? lg : rg, job.into_right ? rg : lg, q, job.into_right, z_lo,
                   z_hi, job.into_right ? rq : lq, job.into_right ? r_gone : l_gone, r)) {
        if (job.into_right)
          fate[job.index] = "in the left image only; no whole outline along its epipolar line";
        return;
      }
      found[k] = std::move(r);
      found_ok[k] = 1;
    });
    // Each recovered outline with the outline it came from: features, matching, reconstruction.
    std::vector<RefinedQuad> nl, nr;
    std::vector<int> nl_from;  // index into lq, or -1 for an outline recovered in the left image
    for (size_t k = 0; k < jobs.size(); ++k) {
      if (!found_ok[k]) continue;
      const Job& job = jobs[k];
      nl.push_back(job.into_right ? lq[job.index] : found[k]);
      nr.push_back(job.into_right ? found[k] : rq[job.index]);
      nl_from.push_back(job.into_right ? job.index : -1);
      if (nl.back().quad.cut_corner) {
        // The chamfer is checked from the image it was found in; the outline found from it
        // carries that image's chamfer ends, not its own.
        (job.into_right ? nl.back() : nr.back()).quad.cut_unconfirmed = true;
        (job.into_right ? nr.back() : nl.back()).quad.cut_unconfirmed = false;
      }
    }
    if (!nl.empty()) {
      std::vector<LabelQuad> nlq, nrq;
      for (const auto& q : nl) nlq.push_back(q.quad);
      for (const auto& q : nr) nrq.push_back(q.quad);
      std::vector<LabelFeatures> nlf, nrf;
      crop_features(lg, rg, nlq, nrq, nlf, nrf);
      const StereoMatches nsm =
          match_labels(nlq, nlf, nrq, nrf, calib, options.matching, false, options.threads);
      // Only each outline with the one it was found from.
      std::vector<const char*> nfate(nl.size(), "recovered, but not matched to its other outline");
      res.recovered_labels =
          reconstruct_pairs(lg, rg, nl, nr, nsm.pairs, true, res.labels, photo_ms, nfate);
      for (size_t k = 0; k < nl.size(); ++k) {
        if (nl_from[k] >= 0) {
          fate[nl_from[k]] = nfate[k];
        } else if (nfate[k] != nullptr) {
          res.dropped.push_back({nl[k].quad.centroid_px, nfate[k]});
        }
      }
    }
  }
  for (size_t i = 0; i < lq.size(); ++i) {
    if (fate[i] != nullptr) res.dropped.push_back({lq[i].quad.centroid_px, fate[i]});
  }
  res.timing.reconstruct_ms = ms_since(t);
  // Photometric work ran inside reconstruction (in parallel); report it under refine as the
  // summed per-label time divided over the workers, and keep reconstruct as wall time.
  res.timing.refine_ms += photo_ms / std::max(1, std::min(options.threads, np));

  // Stage 5: best label first.
  rank_labels(res.labels, options.best_label, options.up_axis);
  res.best = res.labels.empty() ? -1 : 0;
  res.ok = true;
  res.message = "ok: " + std::to_string(res.labels.size()) + " labels (" +
                std::to_string(lq.size()) + " left, " + std::to_string(rq.size()) +
                " right candidates, " + std::to_string(sm.pairs.size()) + " pairs)";
  res.timing.total_ms = ms_since(t_total);
  return res;
}

Result<Pipeline> Pipeline::create(const StereoCalibration& calib, const PipelineOptions& options) {
  if (auto st = validate(calib); !st) return Error{"calibration: " + st.error()};
  if (auto st = options.validate(); !st) return Error{st.error()};
  return Pipeline(std::make_unique<Impl>(calib, options));
}

Pipeline::Pipeline(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
Pipeline::Pipeline(Pipeline&&) noexcept = default;
Pipeline& Pipeline::operator=(Pipeline&&) noexcept = default;
Pipeline::~Pipeline() = default;

PipelineResult Pipeline::run(const cv::Mat& left, const cv::Mat& right) {
  try {
    return impl_->run(left, right);
  } catch (const std::exception& e) {
    // OpenCV reports bad input by exception; run() promises none.
    PipelineResult r;
    r.message = std::string("pipeline failed: ") + e.what();
    return r;
  }
}

const StereoCalibration& Pipeline::calibration() const { return impl_->calib; }
const PipelineOptions& Pipeline::options() const { return impl_->options; }

}  // namespace labelpose
