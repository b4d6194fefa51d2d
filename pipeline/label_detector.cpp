// SPDX-License-Identifier: Apache-2.0
// Label detection: MSER at reduced resolution, outer contour per region, convex quads kept.
#include "pipeline/label_detector.hpp"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <numeric>
#include <opencv2/imgproc.hpp>
#include <utility>

namespace labelpose {

double polygon_area(const std::array<cv::Point2d, 4>& c) {
  double a = 0;
  for (int i = 0; i < 4; ++i) {
    const auto& p = c[i];
    const auto& q = c[(i + 1) % 4];
    a += p.x * q.y - q.x * p.y;
  }
  return 0.5 * a;
}

namespace {

// Where find_inner_label's looks for a box's label put their threshold, in turn, from the box's
// level (0) to the paper's (1). Halfway first; a densely printed label's bright end is more
// print-greyed paper than paper, and there its narrow paper margin breaks up along the outline,
// so lower next: the lower the threshold, the more of the greyed paper joins the margins into one
// outline. At 0.25 a label's thin printed frame still holds where at 0.35 it breaks (bench seed
// 1010, label 6), and the checks on the quad found (size, solidity, paper brighter than what is
// around it) keep the box's cardboard out.
constexpr std::array<double, 3> kInnerLabelLevels{0.5, 0.35, 0.25};
// A region that gives no quad is looked inside for a label when it has at least this many times
// the smallest label's area.
constexpr double kMinHostAreaFactor = 2.0;
// Half size of the closing that merges a label's paper pieces (detection-resolution px).
constexpr int kCloseRadius = 2;

double side(const cv::Point2d& a, const cv::Point2d& b) { return std::hypot(a.x - b.x, a.y - b.y); }

// The means of a quad's two pairs of opposite sides: sides 0 and 2, then sides 1 and 3 (side k
// runs from corner k to k + 1).
std::pair<double, double> mean_opposite_sides(const std::array<cv::Point2d, 4>& c) {
  std::array<double, 4> len{};
  for (int i = 0; i < 4; ++i) len[i] = side(c[i], c[(i + 1) % 4]);
  return {0.5 * (len[0] + len[2]), 0.5 * (len[1] + len[3])};
}

// Clockwise on screen (y down) means positive shoelace area; start at the corner nearest the
// top-left so the order is deterministic.
void normalise_order(LabelQuad& q) {
  if (polygon_area(q.corners_px) < 0) {
    std::reverse(q.corners_px.begin(), q.corners_px.end());
    if (q.cut_index >= 0) q.cut_index = 3 - q.cut_index;
  }
  int start = 0;
  double best = 1e300;
  for (int i = 0; i < 4; ++i) {
    const double s = q.corners_px[i].x + q.corners_px[i].y;
    if (s < best) {
      best = s;
      start = i;
    }
  }
  std::rotate(q.corners_px.begin(), q.corners_px.begin() + start, q.corners_px.end());
  if (q.cut_index >= 0) q.cut_index = (q.cut_index - start + 4) % 4;
}

// Quad (or cut-corner pentagon) from an approximated polygon, in detection-scale pixels.
bool quad_from_polygon(const std::vector<cv::Point>& poly, const DetectionOptions& o,
                       LabelQuad& q) {
  if (poly.size() == 4) {
    for (int i = 0; i < 4; ++i) q.corners_px[i] = cv::Point2d(poly[i].x, poly[i].y);
    return true;
  }
  if (poly.size() != 5) return false;
  std::array<double, 5> len{};
  for (int i = 0; i < 5; ++i) len[i] = side(poly[i], poly[(i + 1) % 5]);
  const int s = static_cast<int>(std::min_element(len.begin(), len.end()) - len.begin());
  const double neighbour = std::min(len[(s + 4) % 5], len[(s + 1) % 5]);
  if (len[s] > o.cut_corner_max_fraction * neighbour) return false;
  // The chamfer is edge s = (poly[s], poly[s+1]); the sides leading to it are (s-1 → s) and
  // (s+2 → s+1). The missing corner is where they meet.
  const cv::Point2d a0 = poly[(s + 4) % 5], a1 = poly[s];
  const cv::Point2d b0 = poly[(s + 2) % 5], b1 = poly[(s + 1) % 5];
  q.chamfer_px = {a1, b1};
  cv::Point2d corner;
  if (!intersect_lines(a0, a1, b0, b1, corner)) return false;
  // A real chamfer leaves the missing corner close by; far away means two nearly parallel sides.
  if (side(corner, a1) > 2.0 * len[s] + 2.0) return false;
  int k = 0;
  for (int i = 0; i < 5; ++i) {
    if (i == s) {
      q.corners_px[k] = corner;
      q.cut_index = k;
      ++k;
    } else if (i == (s + 1) % 5) {
      continue;
    } else {
      q.corners_px[k++] = cv::Point2d(poly[i].x, poly[i].y);
    }
  }
  // When s == 4 the chamfer wraps (poly[4], poly[0]): poly[0] was skipped and the corner was
  // written last; the order around the polygon is still consistent.
  q.cut_corner = true;
  return k == 4;
}

// Mean grey inside the quad and in a ring around it (detection scale).
void quad_contrast(const cv::Mat& img, LabelQuad& q, double ring_px, cv::Mat& scratch) {
  cv::Point2d c(0, 0);
  for (const auto& p : q.corners_px) c += p;
  c *= 0.25;
  std::array<cv::Point, 4> inner{}, outer{};
  for (int i = 0; i < 4; ++i) {
    cv::Point2d d = q.corners_px[i] - c;
    const double n = std::max(1e-9, std::hypot(d.x, d.y));
    const cv::Point2d in = q.corners_px[i] - d * (1.5 / n);
    const cv::Point2d out = q.corners_px[i] + d * ((ring_px * 1.41 + 1.5) / n);
    inner[i] = cv::Point(cvRound(in.x), cvRound(in.y));
    outer[i] = cv::Point(cvRound(out.x), cvRound(out.y));
  }
  cv::Rect box = cv::boundingRect(std::vector<cv::Point>(outer.begin(), outer.end()));
  box &= cv::Rect(0, 0, img.cols, img.rows);
  if (box.area() <= 0) return;
  scratch.create(box.size(), CV_8UC1);
  scratch.setTo(0);
  std::array<cv::Point, 4> oi{}, ii{};
  for (int i = 0; i < 4; ++i) {
    oi[i] = outer[i] - box.tl();
    ii[i] = inner[i] - box.tl();
  }
  cv::fillConvexPoly(scratch, oi.data(), 4, cv::Scalar(1));
  cv::fillConvexPoly(scratch, ii.data(), 4, cv::Scalar(2));
  const cv::Mat roi = img(box);
  std::array<int, 256> hist{};
  double sum_ring = 0;
  int n_in = 0, n_ring = 0;
  for (int y = 0; y < roi.rows; ++y) {
    const auto* m = scratch.ptr<std::uint8_t>(y);
    const auto* g = roi.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x) {
      if (m[x] == 2) {
        ++hist[g[x]];
        ++n_in;
      } else if (m[x] == 1) {
        sum_ring += g[x];
        ++n_ring;
      }
    }
  }
  // The paper level (80th percentile) rather than the mean: dense printing darkens the mean.
  int level = 0, acc = 0;
  while (level < 255 && acc + hist[level] <= 0.8 * n_in) acc += hist[level++];
  q.mean_grey = n_in ? level : 0;
  q.contrast = q.mean_grey - (n_ring ? sum_ring / n_ring : 255.0);
}

// Index of the contour of largest area (0 when there is none), and that area.
size_t largest_contour(const std::vector<std::vector<cv::Point>>& contours, double& area) {
  size_t best = 0;
  area = 0;
  for (size_t i = 0; i < contours.size(); ++i) {
    const double a = cv::contourArea(contours[i]);
    if (a > area) {
      area = a;
      best = i;
    }
  }
  return best;
}

// The pixels a grey level is taken over, and where find_inner_label() looks: a quad, or a region
// whose outline is no quad (see LabelDetector::detect), at full resolution.
struct Host {
  cv::Rect box;    // bounding box, inside the image
  cv::Mat mask;    // box-sized, 255 inside
  double area_px;  // the outline's area
  // The outline's shorter side: a quad's (the mean of two opposite sides), or that of the
  // smallest rectangle around a region's outline.
  double short_side_px = 0;
};

// Rounds `corners`, fills the quad into `mask` (sized to the quad's bounding box within an image
// of `size`) and returns that box.
cv::Rect fill_quad(const std::array<cv::Point2d, 4>& corners, cv::Size size, cv::Mat& mask) {
  std::array<cv::Point, 4> pts{};
  for (int i = 0; i < 4; ++i) pts[i] = cv::Point(cvRound(corners[i].x), cvRound(corners[i].y));
  const cv::Rect box = cv::boundingRect(std::vector<cv::Point>(pts.begin(), pts.end())) &
                       cv::Rect(0, 0, size.width, size.height);
  mask.create(box.size(), CV_8UC1);
  mask.setTo(0);
  for (auto& p : pts) p -= box.tl();
  if (!mask.empty()) cv::fillConvexPoly(mask, pts.data(), 4, cv::Scalar(255));
  return box;
}

Host quad_host(const std::array<cv::Point2d, 4>& corners, double area_px, cv::Size size) {
  Host h;
  h.box = fill_quad(corners, size, h.mask);
  h.area_px = area_px;
  const auto [a, c] = mean_opposite_sides(corners);
  h.short_side_px = std::min(a, c);
  return h;
}

// A region's outline at detection resolution (`s`), filled at full resolution.
Host region_host(const std::vector<cv::Point>& outline, double s, cv::Size size) {
  Host h;
  std::vector<cv::Point> pts;
  pts.reserve(outline.size());
  for (const auto& p : outline) {
    pts.emplace_back(cvRound((p.x + 0.5) / s - 0.5), cvRound((p.y + 0.5) / s - 0.5));
  }
  h.area_px = cv::contourArea(pts);
  const cv::Size2f around = cv::minAreaRect(pts).size;
  h.short_side_px = std::min(around.width, around.height);
  h.box = cv::boundingRect(pts) & cv::Rect(0, 0, size.width, size.height);
  h.mask = cv::Mat::zeros(h.box.size(), CV_8UC1);
  for (auto& p : pts) p -= h.box.tl();
  if (!h.mask.empty())
    cv::fillPoly(h.mask, std::vector<std::vector<cv::Point>>{pts}, cv::Scalar(255));
  return h;
}

// The quad's corners each moved `grow_px` out from its centre, rounded, less `origin`: the pixel
// polygon of the quad and a margin round it, in a mask whose top left is `origin`.
std::array<cv::Point, 4> grown_corners(const std::array<cv::Point2d, 4>& corners, double grow_px,
                                       const cv::Point& origin) {
  cv::Point2d c(0, 0);
  for (const auto& p : corners) c += 0.25 * p;
  std::array<cv::Point, 4> pts{};
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d d = corners[i] - c;
    const cv::Point2d p = corners[i] + d * (grow_px / std::max(1e-9, std::hypot(d.x, d.y)));
    pts[i] = cv::Point(cvRound(p.x), cvRound(p.y)) - origin;
  }
  return pts;
}

// Grey level below which `q` of the pixels of img(box) set in `mask` but outside `inner` (when
// given) lie; `inner` is cleared from `mask`. Printing darkens a label's mean but not its paper
// level, so nesting decisions use this.
double masked_level(const cv::Mat& img, const cv::Rect& box, cv::Mat& mask,
                    const std::array<cv::Point2d, 4>* inner, double q) {
  if (box.area() <= 0) return 0;
  if (inner != nullptr) {
    // Grow the inner quad by 2 px so its anti-aliased outline is not counted as annulus.
    const std::array<cv::Point, 4> in = grown_corners(*inner, 2.0, box.tl());
    cv::fillConvexPoly(mask, in.data(), 4, cv::Scalar(0));
  }
  std::array<int, 256> hist{};
  int n = 0;
  const cv::Mat roi = img(box);
  for (int y = 0; y < roi.rows; ++y) {
    const auto* m = mask.ptr<std::uint8_t>(y);
    const auto* g = roi.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x) {
      if (m[x]) {
        ++hist[g[x]];
        ++n;
      }
    }
  }
  if (n == 0) return 0;
  const int target = static_cast<int>(q * n);
  int acc = 0;
  for (int v = 0; v < 256; ++v) {
    acc += hist[v];
    if (acc > target) return v;
  }
  return 255;
}

// masked_level() over `host`, with `scratch` as the mask.
double host_level(const cv::Mat& img, const Host& host, const std::array<cv::Point2d, 4>* inner,
                  double q, cv::Mat& scratch) {
  host.mask.copyTo(scratch);
  return masked_level(img, host.box, scratch, inner, q);
}

// masked_level() over the quad `outer`, its mask drawn in `scratch`.
double paper_level(const cv::Mat& img, const std::array<cv::Point2d, 4>& outer,
                   const std::array<cv::Point2d, 4>* inner, double q, cv::Mat& scratch) {
  const cv::Rect box = fill_quad(outer, img.size(), scratch);
  return masked_level(img, box, scratch, inner, q);
}

bool point_in_quad(const std::array<cv::Point2d, 4>& c, const cv::Point2d& p) {
  for (int i = 0; i < 4; ++i) {
    const cv::Point2d e = c[(i + 1) % 4] - c[i];
    const cv::Point2d v = p - c[i];
    if (e.x * v.y - e.y * v.x < 0) return false;  // clockwise on screen: inside is to the right
  }
  return true;
}

// The pixels of `host` that find_inner_label_at() weighs: `mask`, the outline moved 2 px in
// (clear of its blur), and `core`, that without the band just inside the outline whose grey is
// the box's own level. The band is 0.08 of the bounding box's shorter side, but at most 0.16 of
// the outline's own: a box turned in the image and seen at a slant has a bounding box several
// times wider than itself (bench seed 3010 at the close geometry, label 9: 189 x 199 px around a
// box 220 x 64 px), and 0.08 of it, 15 px, was half the box's width and held the label's paper.
// Hosts whose bounding box is under twice their shorter side keep the band they had.
void host_pixels(const Host& host, cv::Mat& mask, cv::Mat& core) {
  cv::erode(host.mask, mask, cv::Mat(), cv::Point(-1, -1), 2);
  const int band =
      std::max(3, static_cast<int>(std::min(0.08 * std::min(host.box.width, host.box.height),
                                            0.16 * host.short_side_px)));
  cv::erode(mask, core, cv::Mat(), cv::Point(-1, -1), band);
}

// A box top that carries a label is itself a bright convex quad, and at detection resolution a
// small, densely printed label may not survive as a region of its own. Inside every kept quad,
// the paper (brighter than cardboard) is separated by a threshold at full resolution; when
// it forms a clearly smaller quad whose paper level stands out from the rest, that is the label.
// `paper_over_band` (when given) receives the paper level minus the level of the band just inside
// the outline: near 0 for a label, the label's contrast for a box. Each of kInnerLabelLevels in
// turn places the threshold until one finds the label. `host` is a kept quad, or a region whose
// outline is no quad.
// `mask` and `core` are host_pixels(host).
bool find_inner_label_at(const cv::Mat& gray, const Host& host, const cv::Mat& mask,
                         const cv::Mat& core, const DetectionOptions& o, int close_px,
                         LabelQuad& inner, double* paper_over_band) {
  if (paper_over_band != nullptr) *paper_over_band = 0;
  const cv::Rect box = host.box;
  const cv::Mat roi = gray(box);
  // The box's own level from a band just inside its outline, the paper's from the bright end of
  // the interior; the threshold between them at `level`. (Otsu on the whole interior splits ink
  // from paper-and-cardboard instead when the label is densely printed.)
  std::array<int, 256> hist{}, ring_hist{};
  int n = 0, n_ring = 0;
  for (int y = 0; y < roi.rows; ++y) {
    const auto* m = mask.ptr<std::uint8_t>(y);
    const auto* c = core.ptr<std::uint8_t>(y);
    const auto* g = roi.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x) {
      if (!m[x]) continue;
      ++hist[g[x]];
      ++n;
      if (!c[x]) {
        ++ring_hist[g[x]];
        ++n_ring;
      }
    }
  }
  if (n < 64 || n_ring < 16) return false;
  auto quantile = [](const std::array<int, 256>& h, int count, double q) {
    int acc = 0;
    for (int v = 0; v < 256; ++v) {
      acc += h[v];
      if (acc > q * count) return v;
    }
    return 255;
  };
  const int box_level = quantile(ring_hist, n_ring, 0.5);
  const int paper = quantile(hist, n, 0.95);
  // A label's band may carry print (a frame, a barcode at the edge), but paper shows through in
  // much of it; a box's band is cardboard all round.
  const double over_band = paper - quantile(ring_hist, n_ring, 0.75);
  if (paper_over_band != nullptr) *paper_over_band = over_band;
  if (paper - box_level < 0.5 * o.min_contrast) return false;
  const cv::Mat k =
      cv::getStructuringElement(cv::MORPH_RECT, cv::Size(2 * close_px + 1, 2 * close_px + 1));
  // Inside a box (a cardboard band along the outline), a paper pentagon with one short side is a
  // label with a cut corner: the chamfer may be as long as the rest of the side it cuts. The
  // renderer's chamfers take 15-30 % of the short side, along both sides; tilted, the rest of the
  // short side foreshortens more than the chamfer (seed 7002 at the close geometry, label 4: 33 px
  // against 37 px). Inside a label, such a pentagon is print (seed 6019, label 6).
  DetectionOptions inner_options = o;
  if (over_band >= o.min_contrast) inner_options.cut_corner_max_fraction = 1.0;
  // `with_ink`: print counts as label too (what is darker than the box by as much as the paper
  // threshold is above it).
  auto at_level = [&](double level, bool with_ink) {
    const int thr = static_cast<int>(box_level + level * (paper - box_level));
    cv::Mat bright;
    cv::threshold(roi, bright, thr, 255, cv::THRESH_BINARY);
    if (with_ink) {
      cv::Mat ink;
      cv::threshold(roi, ink, 2 * box_level - thr, 255, cv::THRESH_BINARY_INV);
      bright |= ink;
    }
    bright &= mask;
    cv::morphologyEx(bright, bright, cv::MORPH_CLOSE, k);
    std::vector<std::vector<cv::Point>> contours;
    cv::findContours(bright, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_SIMPLE, box.tl());
    double best_area = 0;
    const size_t best = largest_contour(contours, best_area);
    if (best_area < o.mser_min_area || best_area > 0.8 * host.area_px) return false;
    std::vector<cv::Point> hull, poly;
    cv::convexHull(contours[best], hull);
    const double hull_area = cv::contourArea(hull);
    if (hull_area <= 0 || best_area / hull_area < o.min_solidity) return false;
    cv::approxPolyDP(hull, poly, std::max(1.0, o.rdp_epsilon * cv::arcLength(hull, true)), true);
    if (poly.size() < 4 || poly.size() > 5 || !cv::isContourConvex(poly)) return false;
    LabelQuad q;
    if (!quad_from_polygon(poly, inner_options, q)) return false;
    normalise_order(q);
    q.area_px = polygon_area(q.corners_px);
    if (q.area_px > 0.8 * host.area_px) return false;
    for (int i = 0; i < 4; ++i) {
      if (side(q.corners_px[i], q.corners_px[(i + 1) % 4]) < o.min_side_px) return false;
    }
    cv::Mat scratch;
    // Print counted in: the label's paper is its bright end, not most of it.
    const double in_level =
        paper_level(gray, q.corners_px, nullptr, with_ink ? 0.95 : 0.8, scratch);
    const double around = host_level(gray, host, &q.corners_px, 0.8, scratch);
    if (in_level < around + 0.5 * o.min_contrast) return false;
    q.centroid_px = cv::Point2d(0, 0);
    for (const auto& p : q.corners_px) q.centroid_px += 0.25 * p;
    q.mean_grey = in_level;
    q.contrast = in_level - around;
    inner = q;
    return true;
  };
  for (const double level : kInnerLabelLevels) {
    if (at_level(level, false)) return true;
  }
  // A label whose print (a barcode, a dark block) reaches its outline leaves only a blurred,
  // 1-2 px paper margin there, under every threshold above: the paper alone is notched and fails
  // the solidity test (bench seed 1010, label 12). With a cardboard band along the outline (a box,
  // not a label), paper and print together against the cardboard give the label's outline.
  if (over_band < o.min_contrast) return false;
  for (const double level : kInnerLabelLevels) {
    if (at_level(level, true)) return true;
  }
  return false;
}

// The most labels looked for in one region whose outline is no quad (see LabelDetector::detect),
// and how far (px) each corner of a quad found there is moved out from its centre before the
// quad's pixels are taken out for the next search: past the blur of its outline.
constexpr int kMaxLabelsPerRegion = 4;
constexpr double kClearGrowPx = 3.0;

// Takes the quad, its corners moved kClearGrowPx out from its centre, out of the host's pixels.
void clear_quad(Host& host, const std::array<cv::Point2d, 4>& corners) {
  const std::array<cv::Point, 4> pts = grown_corners(corners, kClearGrowPx, host.box.tl());
  cv::fillConvexPoly(host.mask, pts.data(), 4, cv::Scalar(0));
}

// A box top is seldom evenly lit: light falls off across it, and vignetting darkens one side.
// Where a dim label sits on a bright box, the threshold between the box's level and the paper's
// then cuts through the box top on its bright side and through the paper on its dark side, and no
// paper outline comes out (bench seed 4013, label 12; seed 1010 at the close geometry, label 7).
// So when find_inner_label_at() finds none in a host whose band is clearly darker than its paper
// (cardboard, not a label's own margin: half the contrast, as the gate at its start), the
// shading is fitted as a plane to the band's grey levels, taken out of the host's pixels (the
// band's mean kept), and the search is made once more on that, unless `flatten` is false.
bool find_inner_label(const cv::Mat& gray, const Host& host, const DetectionOptions& o,
                      int close_px, LabelQuad& inner, double* paper_over_band = nullptr,
                      bool flatten = true) {
  if (paper_over_band != nullptr) *paper_over_band = 0;
  const cv::Rect box = host.box;
  if (box.width < 8 || box.height < 8) return false;
  // The same pixels for both searches: the host's outline and box size do not change.
  cv::Mat mask, core;
  host_pixels(host, mask, core);
  double over_band = 0;
  const bool found = find_inner_label_at(gray, host, mask, core, o, close_px, inner, &over_band);
  if (paper_over_band != nullptr) *paper_over_band = over_band;
  if (found || !flatten || over_band < 0.5 * o.min_contrast) return found;
  const cv::Mat roi = gray(box);
  // Least squares for grey = a + b x + c y over the band.
  cv::Matx33d normal = cv::Matx33d::zeros();
  cv::Vec3d rhs(0, 0, 0);
  for (int y = 0; y < roi.rows; ++y) {
    const auto* m = mask.ptr<std::uint8_t>(y);
    const auto* c = core.ptr<std::uint8_t>(y);
    const auto* g = roi.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x) {
      if (!m[x] || c[x]) continue;
      const cv::Vec3d v(1, x, y);
      normal += v * v.t();
      rhs += v * static_cast<double>(g[x]);
    }
  }
  cv::Vec3d abc;
  if (normal(0, 0) < 16 || !cv::solve(normal, rhs, abc, cv::DECOMP_CHOLESKY)) return false;
  const double xm = normal(0, 1) / normal(0, 0), ym = normal(0, 2) / normal(0, 0);
  cv::Mat flat(roi.size(), CV_8UC1);
  for (int y = 0; y < roi.rows; ++y) {
    const auto* g = roi.ptr<std::uint8_t>(y);
    auto* f = flat.ptr<std::uint8_t>(y);
    for (int x = 0; x < roi.cols; ++x)
      f[x] = cv::saturate_cast<std::uint8_t>(g[x] - abc[1] * (x - xm) - abc[2] * (y - ym));
  }
  // The host's own box is the whole of `flat`: what is found there is moved back.
  Host local = host;
  local.box = cv::Rect(0, 0, box.width, box.height);
  double ignored = 0;
  if (!find_inner_label_at(flat, local, mask, core, o, close_px, inner, &ignored)) return false;
  const cv::Point2d shift(box.x, box.y);
  for (auto& p : inner.corners_px) p += shift;
  for (auto& p : inner.chamfer_px) p += shift;
  inner.centroid_px += shift;
  return true;
}

}  // namespace

bool intersect_lines(const cv::Point2d& a0, const cv::Point2d& a1, const cv::Point2d& b0,
                     const cv::Point2d& b1, cv::Point2d& out) {
  const cv::Point2d r = a1 - a0, s = b1 - b0;
  const double den = r.x * s.y - r.y * s.x;
  if (std::abs(den) < 1e-9 * (r.dot(r) + s.dot(s))) return false;
  const cv::Point2d w = b0 - a0;
  const double t = (w.x * s.y - w.y * s.x) / den;
  out = a0 + r * t;
  return true;
}

bool quad_inside(const std::array<cv::Point2d, 4>& corners_px, cv::Size size, double margin_px) {
  for (const auto& p : corners_px) {
    if (p.x < margin_px || p.y < margin_px || p.x > size.width - 1 - margin_px ||
        p.y > size.height - 1 - margin_px) {
      return false;
    }
  }
  return true;
}

LabelDetector::LabelDetector(const DetectionOptions& options, MserRegions regions,
                             RegionCutCorners region_cuts)
    : options_(options), region_cuts_(region_cuts) {
  close_kernel_ = cv::getStructuringElement(cv::MORPH_RECT,
                                            cv::Size(2 * kCloseRadius + 1, 2 * kCloseRadius + 1));
  const double s2 = options.detect_scale * options.detect_scale;
  mser_ = cv::MSER::create(options.mser_delta,
                           std::max(8, static_cast<int>(options.mser_min_area * s2)),
                           std::max(16, static_cast<int>(options.mser_max_area * s2)));
  // OpenCV's second pass is the bright regions' (grey levels inverted); pass2Only skips the first.
  mser_->setPass2Only(regions == MserRegions::bright);
}

LabelDetections LabelDetector::detect(const cv::Mat& gray) {
  const auto t0 = std::chrono::steady_clock::now();
  LabelDetections out;
  const double s = options_.detect_scale;
  const cv::Mat* img = &gray;
  if (s < 0.999) {
    cv::resize(gray, small_, cv::Size(), s, s, cv::INTER_AREA);
    img = &small_;
  }
  std::vector<std::vector<cv::Point>> regions;
  std::vector<cv::Rect> boxes;
  mser_->detectRegions(*img, regions, boxes);

  const double margin = options_.border_margin_px * s;
  const double min_side = options_.min_side_px * s;
  std::vector<LabelQuad> cands;
  std::vector<cv::Rect> seen;
  std::vector<std::vector<cv::Point>> contours;
  std::vector<cv::Point> poly, hull;
  struct HostRegion {
    double area;  // detection resolution
    std::vector<cv::Point> outline;
  };
  std::vector<HostRegion> host_regions;
  for (size_t r = 0; r < regions.size(); ++r) {
    const cv::Rect& b = boxes[r];
    if (b.width < min_side || b.height < min_side) continue;
    ++out.regions;
    // Nested MSER levels of one label give nearly the same box: process one of them.
    bool dup = false;
    for (const auto& o : seen) {
      if (std::abs(o.x - b.x) <= 1 && std::abs(o.y - b.y) <= 1 &&
          std::abs(o.br().x - b.br().x) <= 1 && std::abs(o.br().y - b.br().y) <= 1) {
        dup = true;
        break;
      }
    }
    if (dup) continue;
    seen.push_back(b);
    const bool at_border = b.x <= margin || b.y <= margin || b.br().x >= img->cols - margin ||
                           b.br().y >= img->rows - margin;
    // Padding keeps the closing below from touching the ROI border.
    const int pad = kCloseRadius + 1;
    const cv::Rect roi = cv::Rect(b.x - pad, b.y - pad, b.width + 2 * pad, b.height + 2 * pad) &
                         cv::Rect(0, 0, img->cols, img->rows);
    roi_mask_.create(roi.size(), CV_8UC1);
    roi_mask_.setTo(0);
    for (const auto& p : regions[r]) roi_mask_.at<std::uint8_t>(p.y - roi.y, p.x - roi.x) = 255;
    // Dense printing splits a label's paper into pieces; closing merges them across glyph gaps
    // so the outer contour is the paper's outline (the paper's binary-mask merge, per region).
    cv::morphologyEx(roi_mask_, roi_mask_, cv::MORPH_CLOSE, close_kernel_);
    contours.clear();
    cv::findContours(roi_mask_, contours, cv::RETR_EXTERNAL, cv::CHAIN_APPROX_NONE, roi.tl());
    if (contours.empty()) continue;
    double best_area = 0;
    const size_t best = largest_contour(contours, best_area);
    // A region that gives no quad may be a box whose label is to be looked for inside it.
    auto host = [&] {
      if (best_area >= kMinHostAreaFactor * options_.mser_min_area * s * s)
        host_regions.push_back({best_area, contours[best]});
    };
    if (at_border) {
      host();
      ++out.rejected_border;
      continue;
    }
    // Printing close to the label edge dents the region outline at detection resolution; the
    // convex hull restores the paper's outline. Real notches (occlusion) show as low solidity
    // here and, when subtler, fail the edge fit and the stereo corner check later.
    cv::convexHull(contours[best], hull);
    const double hull_area = cv::contourArea(hull);
    if (hull_area <= 0 || best_area / hull_area < options_.min_solidity) {
      host();
      ++out.rejected_shape;
      continue;
    }
    const double perimeter = cv::arcLength(hull, true);
    cv::approxPolyDP(hull, poly, std::max(1.0, options_.rdp_epsilon * perimeter), true);
    if (poly.size() < 4 || poly.size() > 5 || !cv::isContourConvex(poly)) {
      host();
      ++out.rejected_shape;
      continue;
    }
    LabelQuad q;
    if (!quad_from_polygon(poly, options_, q)) {
      host();
      ++out.rejected_shape;
      continue;
    }
    normalise_order(q);
    const auto [a, c] = mean_opposite_sides(q.corners_px);
    if (std::min(a, c) < min_side || std::max(a, c) / std::min(a, c) > options_.max_aspect_ratio) {
      ++out.rejected_shape;
      continue;
    }
    if (!quad_inside(q.corners_px, img->size(), margin)) {
      ++out.rejected_border;
      continue;
    }
    q.area_px = polygon_area(q.corners_px);
    cands.push_back(q);
  }
  out.polygons = static_cast<int>(cands.size());

  // Contrast: a label is bright paper on darker cardboard.
  cv::Mat scratch;
  std::vector<char> keep(cands.size(), 1);
  for (size_t i = 0; i < cands.size(); ++i) {
    quad_contrast(*img, cands[i], 3.0, scratch);
    if (cands[i].contrast < options_.min_contrast) {
      keep[i] = 0;
      ++out.rejected_contrast;
    }
    cands[i].centroid_px = cv::Point2d(0, 0);
    for (const auto& p : cands[i].corners_px) cands[i].centroid_px += p * 0.25;
  }
  // Nesting: the same label at several MSER levels (similar area) → keep the largest; a quad
  // inside a clearly larger one is either the label on its box (brighter than the box) or printing
  // inside a label (not brighter → drop the printing). For a box with a brighter quad inside, the
  // label is the paper inside the box, found at full resolution (find_inner_label): at detection
  // resolution a label with a printed frame or dense print falls apart into pieces, and a piece
  // must not stand in for the label. When no paper outline is found, the inner quad stays.
  auto to_full = [s](LabelQuad q) {
    // Pixel centres: full = (small + 0.5) / s - 0.5.
    auto full = [s](cv::Point2d& p) {
      p = (p + cv::Point2d(0.5, 0.5)) * (1.0 / s) - cv::Point2d(0.5, 0.5);
    };
    for (auto& p : q.corners_px) full(p);
    for (auto& p : q.chamfer_px) full(p);
    full(q.centroid_px);
    q.area_px /= s * s;
    return q;
  };
  const int close_full = std::max(2, static_cast<int>(kCloseRadius / s));
  std::vector<size_t> order(cands.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(),
            [&](size_t x, size_t y) { return cands[x].area_px > cands[y].area_px; });
  std::vector<LabelQuad> full(cands.size());
  std::vector<char> resolved(cands.size(), 0);  // full[i] already holds the final quad
  std::vector<char> on_box(cands.size(), 0);    // inside a larger, darker quad (its box)
  for (size_t oi = 0; oi < order.size(); ++oi) {
    const size_t i = order[oi];
    if (!keep[i]) continue;
    std::vector<size_t> brighter;
    for (size_t oj = oi + 1; oj < order.size(); ++oj) {
      const size_t j = order[oj];
      if (!keep[j]) continue;
      if (!point_in_quad(cands[i].corners_px, cands[j].centroid_px)) continue;
      ++out.merged;
      if (paper_level(*img, cands[j].corners_px, nullptr, 0.8, scratch) >
          paper_level(*img, cands[i].corners_px, &cands[j].corners_px, 0.8, scratch) +
              options_.min_contrast * 0.5) {
        brighter.push_back(j);
      } else {
        keep[j] = 0;
      }
    }
    if (brighter.empty()) continue;
    // i is a box carrying a label.
    keep[i] = 0;
    for (size_t j : brighter) on_box[j] = 1;
    const LabelQuad box = to_full(cands[i]);
    LabelQuad paper;
    if (!find_inner_label(gray, quad_host(box.corners_px, box.area_px, gray.size()), options_,
                          close_full, paper)) {
      continue;
    }
    // Brighter quads inside the paper outline are pieces of it (or the label itself): the paper
    // outline replaces them all.
    size_t host = cands.size();
    for (size_t j : brighter) {
      if (point_in_quad(paper.corners_px, to_full(cands[j]).centroid_px)) {
        keep[j] = 0;
        host = j;
      }
    }
    if (host == cands.size()) continue;  // the paper found is none of them: keep what MSER gave
    keep[host] = 1;
    full[host] = paper;
    resolved[host] = 1;
  }
  for (size_t i = 0; i < cands.size(); ++i) {
    if (!keep[i]) continue;
    if (resolved[i]) {
      out.quads.push_back(full[i]);
      continue;
    }
    LabelQuad q = to_full(cands[i]);
    LabelQuad inner;
    double paper_over_band = 0;
    if (find_inner_label(gray, quad_host(q.corners_px, q.area_px, gray.size()), options_,
                         close_full, inner, &paper_over_band)) {
      q = inner;
      ++out.merged;
    } else if ((q.cut_corner || !on_box[i]) && paper_over_band >= options_.min_contrast) {
      // Cardboard along the outline, paper inside, and no label made out there: a box whose label
      // is too small, dim or densely printed to separate (with a "cut corner", a box with another
      // box over one of its corners), not a label. Until 24 Dec 2026 only a cut-corner one was
      // dropped; the others went on and were reported for their labels 7-16 mm off (bench seeds
      // 3006, 7003). A quad on a darker box is taken for the label itself: a frame line close
      // to a small label's outline darkens its band as cardboard would (seed 7012, label 0).
      ++out.rejected_contrast;
      continue;
    }
    out.quads.push_back(q);
  }
  // Regions whose outline gives no quad: among them a box merged with a neighbour of its grey, or
  // cut by the image border. A densely printed label on such a box may have no region of its own
  // at detection resolution (its paper in pieces), and no box quad to be found inside: it is looked
  // for inside the region, as inside a box. Largest first; what is found where a quad already is
  // is not new.
  //
  // Such a region often holds more than one box, each with its label, and the search finds the
  // largest paper in it. Until 25 Dec 2026 that was all: at the close geometry, bench scenes 4014,
  // 4015, 6000 and 8001 each lost a label 84-128 px long, in clear view, to a neighbour on the
  // same region. So each quad found is taken out of the region (clear_quad) and the
  // search made again, up to kMaxLabelsPerRegion times. What a later search finds may be a box top
  // brighter than the rest of the region, its label on it: it is looked inside as any quad the
  // detector keeps, and a box with cardboard along its outline and no label made out is dropped
  // (bench scene 7012 at the close geometry: a box with its label found so stood in for the
  // label, which came next and was inside it). A later search does without the second try on
  // the region with its shading taken out: on bench seed 1 at the close geometry, the searches
  // that find nothing more were 0.39 ms each with it and 0.26 ms without, and the quads found were
  // the same (all twelve seeds: the same labels found).
  std::sort(host_regions.begin(), host_regions.end(),
            [](const HostRegion& x, const HostRegion& y) { return x.area > y.area; });
  for (const auto& region : host_regions) {
    Host host = region_host(region.outline, s, gray.size());
    for (int n = 0; n < kMaxLabelsPerRegion; ++n) {
      LabelQuad inner;
      if (!find_inner_label(gray, host, options_, close_full, inner, nullptr, n == 0)) break;
      clear_quad(host, inner.corners_px);
      if (n > 0) {
        LabelQuad label;
        double paper_over_band = 0;
        if (find_inner_label(gray, quad_host(inner.corners_px, inner.area_px, gray.size()),
                             options_, close_full, label, &paper_over_band)) {
          inner = label;
        } else if (paper_over_band >= options_.min_contrast) {
          continue;
        }
      }
      if (!quad_inside(inner.corners_px, gray.size(), options_.border_margin_px)) continue;
      // A cut corner here is as likely a box over the label's corner, the two boxes' tops one
      // region (bench seeds 1-4: three such false positives, against three real cut corners).
      // Until 24 Dec 2026 such a quad was dropped here; the pipeline now reports it only where the
      // rig can tell a box's edge from a chamfer and the other image shows the edges at its cut
      // corner on the label's plane.
      if (inner.cut_corner && region_cuts_ == RegionCutCorners::drop) continue;
      inner.cut_unconfirmed = inner.cut_corner;
      // Inside a quad already found: not new. Around smaller ones: they are pieces of its paper
      // (a densely printed label falls apart at detection resolution), which it replaces.
      bool known = false;
      std::vector<size_t> pieces;
      for (size_t k = 0; k < out.quads.size(); ++k) {
        const LabelQuad& q = out.quads[k];
        if (point_in_quad(q.corners_px, inner.centroid_px)) known = true;
        if (point_in_quad(inner.corners_px, q.centroid_px)) {
          if (q.area_px > 0.8 * inner.area_px) known = true;
          pieces.push_back(k);
        }
      }
      if (known) continue;
      for (auto k = pieces.rbegin(); k != pieces.rend(); ++k)
        out.quads.erase(out.quads.begin() + static_cast<std::ptrdiff_t>(*k));
      out.quads.push_back(inner);
      ++out.found_in_regions;
    }
  }
  out.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

void refine_corners_subpix(const cv::Mat& gray, LabelQuad& quad, double window_px) {
  std::vector<cv::Point2f> pts;
  std::vector<int> idx;
  double min_side = 1e300;
  for (int i = 0; i < 4; ++i) {
    min_side = std::min(min_side, side(quad.corners_px[i], quad.corners_px[(i + 1) % 4]));
    if (i == quad.cut_index) continue;
    pts.emplace_back(static_cast<float>(quad.corners_px[i].x),
                     static_cast<float>(quad.corners_px[i].y));
    idx.push_back(i);
  }
  const int w = std::max(2, std::min(static_cast<int>(window_px), static_cast<int>(min_side / 4)));
  cv::cornerSubPix(gray, pts, cv::Size(w, w), cv::Size(-1, -1),
                   cv::TermCriteria(cv::TermCriteria::EPS + cv::TermCriteria::COUNT, 30, 0.01));
  for (size_t k = 0; k < idx.size(); ++k) {
    const cv::Point2d p(pts[k].x, pts[k].y);
    // cornerSubPix may wander off a weak corner; keep the pixel estimate then.
    if (side(p, quad.corners_px[idx[k]]) < w) quad.corners_px[idx[k]] = p;
  }
}

double print_spread(const cv::Mat& gray, const std::array<cv::Point2d, 4>& corners_px) {
  if (gray.empty() || gray.type() != CV_8UC1) return 0;
  cv::Point2d c(0, 0);
  for (const auto& p : corners_px) c += 0.25 * p;
  std::vector<cv::Point> poly;
  for (const auto& p : corners_px) poly.emplace_back(c + 0.8 * (p - c));
  const cv::Rect box = cv::boundingRect(poly) & cv::Rect(0, 0, gray.cols, gray.rows);
  if (box.width < 4 || box.height < 4) return 0;
  cv::Mat mask = cv::Mat::zeros(box.size(), CV_8U);
  for (auto& p : poly) p -= box.tl();
  cv::fillConvexPoly(mask, poly, 255);
  std::array<int, 256> hist{};
  int n = 0;
  for (int y = 0; y < box.height; ++y) {
    const std::uint8_t* g = gray.ptr<std::uint8_t>(box.y + y) + box.x;
    const std::uint8_t* m = mask.ptr<std::uint8_t>(y);
    for (int x = 0; x < box.width; ++x) {
      if (!m[x]) continue;
      ++hist[g[x]];
      ++n;
    }
  }
  if (n < 16) return 0;
  auto percentile = [&](double f) {
    int acc = 0;
    for (int v = 0; v < 256; ++v) {
      acc += hist[v];
      if (acc >= f * n) return v;
    }
    return 255;
  };
  const int hi = percentile(0.98), lo = percentile(0.02);
  return hi > 0 ? static_cast<double>(hi - lo) / hi : 0;
}

}  // namespace labelpose
