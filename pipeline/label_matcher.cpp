// SPDX-License-Identifier: Apache-2.0
// Label matching: SIFT on label crops, ratio/rotation/scale/uniqueness and epipolar constraints,
// label pairing by votes.
#include "pipeline/label_matcher.hpp"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <opencv2/calib3d.hpp>
#include <opencv2/imgproc.hpp>
#include <opencv2/video/tracking.hpp>

namespace labelpose {
namespace {

// OpenCV packs the octave into the low byte (signed) of KeyPoint::octave.
int octave_of(const cv::KeyPoint& k) {
  int o = k.octave & 255;
  return o < 128 ? o : o - 256;
}

double angle_diff_deg(double a, double b) {
  double d = std::fmod(std::abs(a - b), 360.0);
  return d > 180 ? 360 - d : d;
}

// Label mask shrunk toward the centroid so keypoints lie on the paper, not on the cardboard.
void fill_label_mask(cv::Mat& mask, const LabelQuad& q, cv::Point offset, double shrink_px) {
  std::array<cv::Point, 4> pts{};
  for (int i = 0; i < 4; ++i) {
    cv::Point2d d = q.corners_px[i] - q.centroid_px;
    const double n = std::max(1e-9, std::hypot(d.x, d.y));
    const cv::Point2d p = q.corners_px[i] - d * (shrink_px / n);
    pts[i] = cv::Point(cvRound(p.x) - offset.x, cvRound(p.y) - offset.y);
  }
  cv::fillConvexPoly(mask, pts.data(), 4, cv::Scalar(255));
}

cv::Rect label_box(const LabelQuad& q, int margin, cv::Size size) {
  double x0 = 1e300, y0 = 1e300, x1 = -1e300, y1 = -1e300;
  for (const auto& p : q.corners_px) {
    x0 = std::min(x0, p.x);
    y0 = std::min(y0, p.y);
    x1 = std::max(x1, p.x);
    y1 = std::max(y1, p.y);
  }
  cv::Rect r(cv::Point(static_cast<int>(std::floor(x0)) - margin,
                       static_cast<int>(std::floor(y0)) - margin),
             cv::Point(static_cast<int>(std::ceil(x1)) + margin + 1,
                       static_cast<int>(std::ceil(y1)) + margin + 1));
  return r & cv::Rect(0, 0, size.width, size.height);
}

// Undistorted pixel position of a label's centroid, for the epipolar band test.
cv::Point2d centroid_undistorted(const LabelQuad& q, const cv::Matx33d& M, const cv::Mat& D) {
  std::vector<cv::Point2d> in{q.centroid_px}, und;
  cv::undistortPoints(in, und, M, D, cv::noArray(), M);
  return und[0];
}

// Right centroid within `band` px of the left centroid's epipolar line.
bool in_band(const cv::Matx33d& F, const cv::Point2d& l, const cv::Point2d& r, double band) {
  const cv::Vec3d line = F * cv::Vec3d(l.x, l.y, 1);
  return std::abs(line.dot(cv::Vec3d(r.x, r.y, 1))) / std::hypot(line[0], line[1]) <= band;
}

struct Vote {
  int right = -1;
  std::vector<FeatureMatch> matches;
};

// One-to-one pairing, strongest vote first; votes under min_matches are not counted.
std::vector<LabelPair> pair_by_votes(std::vector<std::vector<Vote>>& votes, size_t nr,
                                     int min_matches) {
  struct Edge {
    int l, r;
    size_t n;
  };
  std::vector<Edge> edges;
  for (size_t i = 0; i < votes.size(); ++i) {
    for (const auto& v : votes[i]) {
      if (static_cast<int>(v.matches.size()) >= min_matches)
        edges.push_back({static_cast<int>(i), v.right, v.matches.size()});
    }
  }
  std::sort(edges.begin(), edges.end(), [](const Edge& a, const Edge& b) { return a.n > b.n; });
  std::vector<char> lused(votes.size(), 0), rused(nr, 0);
  std::vector<LabelPair> pairs;
  for (const auto& e : edges) {
    if (lused[e.l] || rused[e.r]) continue;
    lused[e.l] = rused[e.r] = 1;
    LabelPair p;
    p.left = e.l;
    p.right = e.r;
    for (auto& v : votes[e.l]) {
      if (v.right == e.r) p.matches = std::move(v.matches);
    }
    pairs.push_back(std::move(p));
  }
  std::sort(pairs.begin(), pairs.end(),
            [](const LabelPair& a, const LabelPair& b) { return a.left < b.left; });
  return pairs;
}

// per_left(i) for every left label i, spread over the workers when there are several.
template <typename F>
void for_each_left(size_t nl, int threads, F&& per_left) {
  if (threads > 1 && nl > 1) {
    cv::parallel_for_(cv::Range(0, static_cast<int>(nl)), [&](const cv::Range& range) {
      for (int i = range.start; i < range.end; ++i) per_left(static_cast<size_t>(i));
    });
  } else {
    for (size_t i = 0; i < nl; ++i) per_left(i);
  }
}

// What both matchers keep: the undistorted centroids for the band test, and per left label its
// votes and counters (each written by the worker that has that label only).
struct Ballot {
  Ballot(const std::vector<LabelQuad>& left, const std::vector<LabelQuad>& right,
         const StereoCalibration& calib)
      : lc(left.size()),
        rc(right.size()),
        votes(left.size()),
        cand_count(left.size(), 0),
        epi_rej(left.size(), 0) {
    for (size_t i = 0; i < left.size(); ++i)
      lc[i] = centroid_undistorted(left[i], calib.M1, calib.D1);
    for (size_t j = 0; j < right.size(); ++j)
      rc[j] = centroid_undistorted(right[j], calib.M2, calib.D2);
  }
  // The counters summed and the labels paired, once every left label has its votes.
  void tally(StereoMatches& out, int min_matches) {
    for (size_t i = 0; i < votes.size(); ++i) {
      out.candidate_matches += cand_count[i];
      out.epipolar_rejected += epi_rej[i];
    }
    out.pairs = pair_by_votes(votes, rc.size(), min_matches);
  }
  std::vector<cv::Point2d> lc, rc;
  std::vector<std::vector<Vote>> votes;
  std::vector<int> cand_count, epi_rej;
};

constexpr double kSiftContrast = 0.04;
constexpr double kMaskShrinkPx = 2.0;
// Shorter side (px) a label crop is reduced to before SIFT when it is larger.
constexpr double kFeatureShortSidePx = 48.0;
// Tracking: the Lucas-Kanade window (px); the room both crops leave round the label's box, on
// top of the window, for the search; how close a track back must come to its start; corners
// tracked per label; the largest area ratio of two outlines tracked against each other.
constexpr int kTrackWindowPx = 11;
constexpr int kTrackSearchPx = 8;
constexpr float kTrackBackPx = 0.5f;
constexpr int kTrackPoints = 50;
constexpr double kTrackAreaRatio = 1.5;

}  // namespace

double epipolar_error_px(const cv::Matx33d& F, const cv::Point2d& l, const cv::Point2d& r) {
  const cv::Vec3d xl(l.x, l.y, 1), xr(r.x, r.y, 1);
  const cv::Vec3d Fx = F * xl;
  const cv::Vec3d Ftx = F.t() * xr;
  const double num = xr.dot(Fx);
  const double d1 = num * num / (Fx[0] * Fx[0] + Fx[1] * Fx[1] + 1e-300);
  const double d2 = num * num / (Ftx[0] * Ftx[0] + Ftx[1] * Ftx[1] + 1e-300);
  return std::sqrt(d1 + d2);
}

LabelFeatures extract_label_features(const cv::Mat& gray, const LabelQuad& quad,
                                     const MatchingOptions& options) {
  LabelFeatures f;
  // SIFT discards keypoints within 5 px of the crop border; the margin keeps the label clear.
  const cv::Rect box = label_box(quad, options.roi_margin_px + 5, gray.size());
  if (box.width < 16 || box.height < 16) return f;
  cv::Mat mask = cv::Mat::zeros(box.size(), CV_8UC1);
  fill_label_mask(mask, quad, box.tl(), kMaskShrinkPx);
  // OpenCV's SIFT doubles its input before the first octave. The features only seed the plane
  // (corners and the photometric refinement decide it), so a crop halved first gives SIFT the
  // label at its own resolution and costs a quarter of the time.
  // Large labels (close rigs) are reduced so their shorter side spans kFeatureShortSidePx: that
  // still gives SIFT its features per label, at a fraction of the cost.
  double short_side = 1e300;
  for (int k = 0; k < 2; ++k) {
    const double a = cv::norm(quad.corners_px[k + 1] - quad.corners_px[k]);
    const double b = cv::norm(quad.corners_px[(k + 3) % 4] - quad.corners_px[k + 2]);
    short_side = std::min(short_side, 0.5 * (a + b));
  }
  const double scale = std::min(options.feature_scale, kFeatureShortSidePx / short_side);
  cv::Mat crop = gray(box), small_mask = mask;
  if (scale < 0.999) {
    cv::resize(gray(box), crop, cv::Size(), scale, scale, cv::INTER_AREA);
    cv::resize(mask, small_mask, crop.size(), 0, 0, cv::INTER_NEAREST);
  }
  // SIFT at kSiftContrast, and again at a third of it when that gives fewer than
  // min_features_per_label, in one pass: a keypoint passes OpenCV's contrast test when its
  // response (|DoG| at the extremum) times the layers per octave reaches the threshold, and the
  // strongest max_features_per_label of the low threshold's keypoints hold every one of the
  // strongest at the high threshold. (OpenCV also pre-filters extrema on their raw DoG value at
  // half the threshold; an extremum under that at the high threshold and over it after the
  // sub-pixel fit would differ. On 240 bench crops the two ways gave identical keypoints and
  // descriptors.) The pyramid is built once (most label crops at the paper geometry took the
  // second pass, a whole second SIFT).
  constexpr int kOctaveLayers = 3;
  auto sift = cv::SIFT::create(options.max_features_per_label, kOctaveLayers, kSiftContrast / 3);
  sift->detectAndCompute(crop, small_mask, f.keypoints, f.descriptors);
  std::vector<int> strong;
  for (int k = 0; k < static_cast<int>(f.keypoints.size()); ++k) {
    if (f.keypoints[k].response * kOctaveLayers >= kSiftContrast) strong.push_back(k);
  }
  if (static_cast<int>(strong.size()) >= options.min_features_per_label &&
      strong.size() < f.keypoints.size()) {
    std::vector<cv::KeyPoint> kept;
    cv::Mat desc(static_cast<int>(strong.size()), f.descriptors.cols, f.descriptors.type());
    for (int i = 0; i < static_cast<int>(strong.size()); ++i) {
      kept.push_back(f.keypoints[strong[i]]);
      f.descriptors.row(strong[i]).copyTo(desc.row(i));
    }
    f.keypoints = std::move(kept);
    f.descriptors = desc;
  }
  const float inv = static_cast<float>(1.0 / scale);
  for (auto& k : f.keypoints) {
    // Pixel centres: full = (small + 0.5) / scale - 0.5.
    k.pt = (k.pt + cv::Point2f(0.5f, 0.5f)) * inv - cv::Point2f(0.5f, 0.5f) +
           cv::Point2f(static_cast<float>(box.x), static_cast<float>(box.y));
    k.size *= inv;
  }
  return f;
}

std::vector<LabelFeatures> extract_features_whole_image(const cv::Mat& gray,
                                                        const std::vector<LabelQuad>& quads,
                                                        const MatchingOptions& options) {
  std::vector<LabelFeatures> out(quads.size());
  if (quads.empty()) return out;
  cv::Mat mask = cv::Mat::zeros(gray.size(), CV_8UC1);
  for (const auto& q : quads) fill_label_mask(mask, q, cv::Point(0, 0), kMaskShrinkPx);
  const int nfeatures = options.max_features_per_label * static_cast<int>(quads.size());
  auto sift = cv::SIFT::create(nfeatures, 3, kSiftContrast);
  std::vector<cv::KeyPoint> kps;
  cv::Mat desc;
  sift->detectAndCompute(gray, mask, kps, desc);
  std::vector<std::vector<int>> rows(quads.size());
  for (size_t k = 0; k < kps.size(); ++k) {
    for (size_t i = 0; i < quads.size(); ++i) {
      std::vector<cv::Point2f> poly;
      for (const auto& p : quads[i].corners_px)
        poly.emplace_back(static_cast<float>(p.x), static_cast<float>(p.y));
      if (cv::pointPolygonTest(poly, kps[k].pt, false) >= 0) {
        rows[i].push_back(static_cast<int>(k));
        break;
      }
    }
  }
  for (size_t i = 0; i < quads.size(); ++i) {
    out[i].descriptors.create(static_cast<int>(rows[i].size()), desc.cols, CV_32F);
    for (size_t r = 0; r < rows[i].size(); ++r) {
      out[i].keypoints.push_back(kps[rows[i][r]]);
      desc.row(rows[i][r]).copyTo(out[i].descriptors.row(static_cast<int>(r)));
    }
  }
  return out;
}

void undistort_features(LabelFeatures& f, const cv::Matx33d& M, const cv::Mat& dist) {
  f.undistorted.clear();
  if (f.keypoints.empty()) return;
  std::vector<cv::Point2d> raw, und;
  raw.reserve(f.keypoints.size());
  for (const auto& k : f.keypoints) raw.emplace_back(k.pt.x, k.pt.y);
  cv::undistortPoints(raw, und, M, dist);
  f.undistorted = std::move(und);
}

StereoMatches match_labels(const std::vector<LabelQuad>& left_quads,
                           const std::vector<LabelFeatures>& left_features,
                           const std::vector<LabelQuad>& right_quads,
                           const std::vector<LabelFeatures>& right_features,
                           const StereoCalibration& calib, const MatchingOptions& options,
                           bool all_candidates, int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  StereoMatches out;
  const cv::Matx33d F = calib.fundamental();
  const size_t nl = left_quads.size(), nr = right_quads.size();
  Ballot ballot(left_quads, right_quads, calib);

  auto match_one = [&](size_t i) {
    const LabelFeatures& lf = left_features[i];
    if (lf.keypoints.size() < 2) return;
    // Candidate right labels: centroid within the epipolar band of the left centroid.
    std::vector<int> cands;
    for (size_t j = 0; j < nr; ++j) {
      if (right_features[j].keypoints.empty()) continue;
      if (!all_candidates && !in_band(F, ballot.lc[i], ballot.rc[j], options.centroid_band_px))
        continue;
      cands.push_back(static_cast<int>(j));
    }
    if (cands.empty()) return;
    // Stack the candidates' descriptors; remember which label each row came from.
    int rows = 0;
    for (int j : cands) rows += right_features[j].descriptors.rows;
    cv::Mat desc(rows, lf.descriptors.cols, CV_32F);
    std::vector<std::pair<int, int>> origin(rows);
    int r = 0;
    for (int j : cands) {
      const cv::Mat& d = right_features[j].descriptors;
      d.copyTo(desc.rowRange(r, r + d.rows));
      for (int k = 0; k < d.rows; ++k) origin[r + k] = {j, k};
      r += d.rows;
    }
    if (rows < 2) return;
    cv::BFMatcher bf(cv::NORM_L2);
    std::vector<std::vector<cv::DMatch>> knn;
    bf.knnMatch(lf.descriptors, desc, knn, 2);
    // Uniqueness: a right keypoint claimed by two left keypoints is dropped for both.
    std::vector<int> claimed(rows, 0);
    std::vector<int> accepted(knn.size(), -1);
    for (size_t q = 0; q < knn.size(); ++q) {
      if (knn[q].size() < 2) continue;
      const auto& m1 = knn[q][0];
      const auto& m2 = knn[q][1];
      if (!(m1.distance < options.ratio * m2.distance)) continue;
      const auto [j, k] = origin[m1.trainIdx];
      const cv::KeyPoint& kl = lf.keypoints[q];
      const cv::KeyPoint& kr = right_features[j].keypoints[k];
      if (angle_diff_deg(kl.angle, kr.angle) > options.max_rotation_deg) continue;
      if (std::abs(octave_of(kl) - octave_of(kr)) > options.max_octave_difference) continue;
      accepted[q] = m1.trainIdx;
      ++claimed[m1.trainIdx];
    }
    std::map<int, std::vector<FeatureMatch>> by_label;
    for (size_t q = 0; q < knn.size(); ++q) {
      if (accepted[q] < 0 || claimed[accepted[q]] != 1) continue;
      ++ballot.cand_count[i];
      const auto [j, k] = origin[accepted[q]];
      FeatureMatch m;
      m.left = lf.undistorted[q];
      m.right = right_features[j].undistorted[k];
      m.left_px = cv::Point2d(lf.keypoints[q].pt.x, lf.keypoints[q].pt.y);
      m.right_px =
          cv::Point2d(right_features[j].keypoints[k].pt.x, right_features[j].keypoints[k].pt.y);
      m.epipolar_px = epipolar_error_px(F, normalised_to_px(calib.M1, m.left),
                                        normalised_to_px(calib.M2, m.right));
      if (m.epipolar_px > options.epipolar_threshold_px) {
        ++ballot.epi_rej[i];
        continue;
      }
      by_label[j].push_back(m);
    }
    for (auto& [j, ms] : by_label) ballot.votes[i].push_back(Vote{j, std::move(ms)});
  };
  for_each_left(nl, threads, match_one);
  ballot.tally(out, options.min_label_matches);
  out.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

std::vector<int> band_candidates(const std::vector<LabelQuad>& left_quads,
                                 const std::vector<LabelQuad>& right_quads,
                                 const StereoCalibration& calib, const MatchingOptions& options) {
  const cv::Matx33d F = calib.fundamental();
  std::vector<cv::Point2d> lc;
  for (const auto& q : left_quads) lc.push_back(centroid_undistorted(q, calib.M1, calib.D1));
  std::vector<int> out;
  for (size_t j = 0; j < right_quads.size(); ++j) {
    const cv::Point2d rc = centroid_undistorted(right_quads[j], calib.M2, calib.D2);
    for (const auto& l : lc) {
      if (in_band(F, l, rc, options.centroid_band_px)) {
        out.push_back(static_cast<int>(j));
        break;
      }
    }
  }
  return out;
}

StereoMatches track_labels(const cv::Mat& lg, const cv::Mat& rg,
                           const std::vector<LabelQuad>& left_quads,
                           const std::vector<LabelQuad>& right_quads,
                           const StereoCalibration& calib, const MatchingOptions& options,
                           int threads) {
  const auto t0 = std::chrono::steady_clock::now();
  StereoMatches out;
  const cv::Matx33d F = calib.fundamental();
  const size_t nl = left_quads.size(), nr = right_quads.size();
  Ballot ballot(left_quads, right_quads, calib);
  const cv::Size win(kTrackWindowPx, kTrackWindowPx);
  const cv::TermCriteria stop(cv::TermCriteria::COUNT | cv::TermCriteria::EPS, 10, 0.03);

  auto track_one = [&](size_t i) {
    const LabelQuad& q = left_quads[i];
    const cv::Rect lbox = label_box(q, kTrackWindowPx, lg.size());
    if (lbox.width < 16 || lbox.height < 16) return;
    cv::Mat mask = cv::Mat::zeros(lbox.size(), CV_8UC1);
    fill_label_mask(mask, q, lbox.tl(), kMaskShrinkPx);
    std::vector<cv::Point2f> pl;
    cv::goodFeaturesToTrack(lg(lbox), pl, kTrackPoints, 0.01, 4, mask, 3);
    if (pl.size() < 2) return;
    std::vector<cv::Point2d> l_raw, l_und;
    for (const auto& p : pl) l_raw.emplace_back(p.x + lbox.x, p.y + lbox.y);
    cv::undistortPoints(l_raw, l_und, calib.M1, calib.D1);
    std::vector<cv::Point2f> pc, pr, pb;
    cv::Mat rmatched;
    std::vector<uchar> st, st_back;
    std::vector<float> err;
    const cv::Rect image(0, 0, lg.cols, lg.rows);
    for (size_t j = 0; j < nr; ++j) {
      if (!in_band(F, ballot.lc[i], ballot.rc[j], options.centroid_band_px)) continue;
      // Outlines of one label differ little in size between the two views; one much larger or
      // smaller is another outline (the box in one image, the label in the other), whose
      // centroid is no start for the tracks: such pairs are left to SIFT.
      const double area_ratio = std::abs(polygon_area(right_quads[j].corners_px)) /
                                std::max(1e-9, std::abs(polygon_area(q.corners_px)));
      if (area_ratio > kTrackAreaRatio || area_ratio < 1 / kTrackAreaRatio) continue;
      // Two crops of one size (Lucas-Kanade's pyramids must match): the left label's box with
      // room to search, and the same box moved by the centroids' offset.
      const cv::Point2d d = right_quads[j].centroid_px - q.centroid_px;
      const cv::Point shift(cvRound(d.x), cvRound(d.y));
      const cv::Rect lcrop =
          cv::Rect(lbox.x - kTrackSearchPx, lbox.y - kTrackSearchPx,
                   lbox.width + 2 * kTrackSearchPx, lbox.height + 2 * kTrackSearchPx) &
          image & (image - shift);
      const cv::Rect rcrop = lcrop + shift;
      if (lcrop.width < 16 || lcrop.height < 16) continue;
      const cv::Point2f to_crop(static_cast<float>(lbox.x - lcrop.x),
                                static_cast<float>(lbox.y - lcrop.y));
      const cv::Point2f rest(static_cast<float>(d.x - shift.x), static_cast<float>(d.y - shift.y));
      pc.resize(pl.size());
      pr.resize(pl.size());
      for (size_t k = 0; k < pl.size(); ++k) {
        pc[k] = pl[k] + to_crop;
        pr[k] = pc[k] + rest;
      }
      // Lucas-Kanade assumes equal grey in both images; the cameras' gain and offset differ.
      // The right crop is mapped onto the left's mean and spread inside the label.
      cv::Scalar ml, sl, mr, sr;
      cv::meanStdDev(lg(lcrop), ml, sl);
      cv::meanStdDev(rg(rcrop), mr, sr);
      const double gain = sr[0] > 1e-6 ? sl[0] / sr[0] : 1.0;
      rg(rcrop).convertTo(rmatched, CV_8U, gain, ml[0] - gain * mr[0]);
      cv::calcOpticalFlowPyrLK(lg(lcrop), rmatched, pc, pr, st, err, win, 2, stop,
                               cv::OPTFLOW_USE_INITIAL_FLOW);
      pb = pc;
      cv::calcOpticalFlowPyrLK(rmatched, lg(lcrop), pr, pb, st_back, err, win, 2, stop,
                               cv::OPTFLOW_USE_INITIAL_FLOW);
      std::vector<cv::Point2d> r_raw;
      std::vector<int> which;
      std::vector<cv::Point2f> rpoly;
      for (const auto& c : right_quads[j].corners_px)
        rpoly.emplace_back(static_cast<float>(c.x - rcrop.x), static_cast<float>(c.y - rcrop.y));
      for (size_t k = 0; k < pl.size(); ++k) {
        if (!st[k] || !st_back[k]) continue;
        const cv::Point2f back = pb[k] - pc[k];
        if (back.dot(back) > kTrackBackPx * kTrackBackPx) continue;
        if (cv::pointPolygonTest(rpoly, pr[k], false) < 0) continue;
        r_raw.emplace_back(pr[k].x + rcrop.x, pr[k].y + rcrop.y);
        which.push_back(static_cast<int>(k));
      }
      if (r_raw.empty()) continue;
      std::vector<cv::Point2d> r_und;
      cv::undistortPoints(r_raw, r_und, calib.M2, calib.D2);
      Vote v{static_cast<int>(j), {}};
      for (size_t m = 0; m < r_raw.size(); ++m) {
        ++ballot.cand_count[i];
        FeatureMatch fm;
        fm.left = l_und[which[m]];
        fm.right = r_und[m];
        fm.left_px = l_raw[which[m]];
        fm.right_px = r_raw[m];
        fm.epipolar_px = epipolar_error_px(F, normalised_to_px(calib.M1, fm.left),
                                           normalised_to_px(calib.M2, fm.right));
        if (fm.epipolar_px > options.epipolar_threshold_px) {
          ++ballot.epi_rej[i];
          continue;
        }
        v.matches.push_back(fm);
      }
      if (!v.matches.empty()) ballot.votes[i].push_back(std::move(v));
    }
  };
  for_each_left(nl, threads, track_one);
  ballot.tally(out, options.min_label_matches);
  out.time_ms =
      std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  return out;
}

}  // namespace labelpose
