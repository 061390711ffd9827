//! `DetectorConfig`: every threshold of the pipeline, with its default. An
//! ablation or a sweep is a TOML file, not a code change.

use crate::error::{Error, Result};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Which of the paper's three tests run. A switched-off test passes everything.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Stages {
    /// Criterion 1, the gap hypothesis (g > t on both sides, width <= d). (default: true)
    pub gap: bool,
    /// Criterion 3, parallel boundary lines. (default: true)
    pub parallel: bool,
    /// Criterion 2, the occlusion filter along the approach. (default: true)
    pub occlusion: bool,
    /// The support model: the dominant plane is found, its segments get no
    /// hypotheses and the space below it is solid. (default: true)
    pub support: bool,
}

impl Default for Stages {
    fn default() -> Self {
        Stages {
            gap: true,
            parallel: true,
            occlusion: true,
            support: true,
        }
    }
}

/// A region of interest: the box, in the camera frame (m; x right, y down,
/// z forward), that holds the objects, as the paper's object bounding box.
/// Points outside it are no input: keep the table top in it, or the
/// support model has no plane to find.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Roi {
    pub min: [f64; 3],
    pub max: [f64; 3],
}

impl Roi {
    pub fn contains(&self, p: [f64; 3]) -> bool {
        (0..3).all(|k| (self.min[k]..=self.max[k]).contains(&p[k]))
    }
}

/// All detector thresholds. Lengths in metres, angles in degrees.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DetectorConfig {
    pub stages: Stages,
    /// Only points inside this box are seen. (default: none, the whole frame)
    #[serde(skip_serializing_if = "Option::is_none")]
    pub roi: Option<Roi>,

    // --- input: cloud, normals, curvature
    /// Half-size of the neighbourhood for normals and curvature, on the surface (m);
    /// in pixels r = normal_radius fx / z, at least 2. (default: 0.01)
    pub normal_radius: f64,
    /// Largest pixel half-size of that neighbourhood. (default: 8)
    pub normal_max_radius_px: usize,
    /// Neighbours whose depths differ by more than this fraction of the depth are
    /// on another surface: never mixed into a normal, never grown into. A
    /// normal's window with no such break between consecutive readings lies
    /// on one surface; one with a break keeps only the points within this
    /// fraction of its centre's depth. (default: 0.02)
    pub discontinuity_ratio: f32,
    /// Next to a discontinuity the normal comes from a small window (7 x 7 px,
    /// sharp at creases) unless its standard error, sqrt(lambda_min / (N
    /// lambda_mid)) for a plane fit, exceeds this angle; then from the full
    /// one, on the centre's surface only. On a noisy sensor the small window
    /// leaves the faces of small objects too ragged to grow. (default: 1.0)
    pub edge_normal_error_deg: f32,

    // --- segmentation: region-growing segments (Rabbani 2006, PCL semantics)
    /// A neighbour joins a segment when its normal is within this angle of the seed's. (default: 4.0)
    pub smoothness_deg: f32,
    /// A member becomes a seed when its curvature (lambda_min / trace) is below this.
    /// PCL's default; a flat face a few centimetres across, its window cropped
    /// by the face's edges, reads 0.03-0.06 through Kinect noise. (default: 0.05)
    pub curvature_threshold: f32,
    /// Segments with fewer points are dropped. (default: 60)
    pub min_segment_points: usize,
    /// Planar segments take back the unsegmented pixels beside them within this
    /// distance of their plane: the crease band where normals blur (m). (default: 0.003)
    pub plane_tolerance: f64,
    /// A segment whose in-plane PCA variances are this close (minor / major)
    /// has arbitrary PCA axes (a square face): it takes the sides of its
    /// minimum-area bounding rectangle instead. 1 keeps PCA always. (default: 0.7)
    pub pca_ambiguous_ratio: f64,

    // --- the support: the frame's dominant plane (RANSAC)
    /// Inlier distance of the plane; a segment with 80 % of its points this
    /// close to it is part of the support (m). (default: 0.01)
    pub support_distance: f64,
    /// RANSAC iterations. (default: 200)
    pub support_iterations: usize,
    /// Seed of the RANSAC draws. (default: 1)
    pub support_seed: u64,
    /// The plane is the support only when it holds this share of the valid
    /// points (else no support is assumed). (default: 0.2)
    pub support_min_fraction: f64,
    /// How close the fingers and the palm may come to the support (m). (default: 0.003)
    pub support_clearance: f64,
    /// A handle's centre stands at least this high above the support (m). (default: 0.01)
    pub min_object_height: f64,
    /// A segment longer than this is fixed structure (a bin's wall or rim, a
    /// table edge), not an object: it gets no hypotheses; objects to pick
    /// are shorter (m). (default: 0.25)
    pub max_object_length: f64,
    /// A piece of such structure broken off by noise joins it when coplanar
    /// and this close to it (m). (default: 0.01)
    pub structure_join_distance: f64,

    // --- stage 1: the gap test (criterion 1)
    /// Hypothesis centres sampled along each segment, across the closing axis. (default: 3)
    pub centres_per_axis: usize,
    /// Free space a finger needs beyond its thickness t beside the object (m). (default: 0.004)
    pub gap_margin: f64,
    /// The least clearance each side between an open finger and the object's
    /// measured span (m): a span fits the opening d only with it. The hand
    /// opens to the span plus `gap_margin` each side where d allows, else to
    /// d. About two pixels' footprint at the working distance (0.8 mm a pixel
    /// at 0.45 m with a 525 px focal length): the uncertainty of a measured
    /// edge. (default: 0.002)
    pub opening_clearance: f64,
    /// Points a finger slab may hold and still count as free (sensor noise). (default: 4)
    pub gap_noise_points: usize,
    /// Shallowest useful grasp: how far the fingers must reach below the top
    /// where there is no free gap for their full length l (m). (default: 0.008)
    pub min_grasp_depth: f64,
    /// Stage 1 tries the grasp at the fingers' full length l first, then
    /// this much shallower each time down to `min_grasp_depth` (m). (default: 0.01)
    pub depth_step: f64,
    /// The fingers must reach this far past the object's widest part between
    /// them (m): closing above it squeezes the object out. (default: 0.005)
    pub widest_margin: f64,
    /// Unseen space is not free space: a finger slab at the grasp (stage 1),
    /// or a finger's or the palm's swept box (stage 3), more than this share
    /// of whose volume lies behind observed surfaces is blocked; 1 turns the
    /// test off. (default: 0.25)
    pub max_unseen_fraction: f64,
    /// Behind a surface by more than this (m) is unseen: sensor noise and the
    /// object's own skin are not. (default: 0.01)
    pub unseen_margin: f64,

    // --- stage 2: boundary lines and the parallel test (criterion 3)
    /// Gaussian sigma of the Canny pre-blur (px), as PCL's RGB Canny. (default: 1.0)
    pub canny_sigma: f32,
    /// Canny hysteresis thresholds on the Sobel magnitude of (r+g+b)/3. (default: 40, 100)
    pub canny_low: f32,
    pub canny_high: f32,
    /// Depth edges: a jump larger than this fraction of the depth between neighbours. (default: 0.02)
    pub depth_edge_ratio: f32,
    /// Depth edges: curvature above this marks a high-curvature (crease) edge. (default: 0.06)
    pub curvature_edge_threshold: f32,
    /// A segment boundary point is kept (E_v) when a colour or depth edge lies
    /// within this along the closing axis, either way (px). (default: 2)
    pub edge_radius_px: usize,
    /// ... or this far outwards: a curved surface's segment ends before its silhouette (px). (default: 8)
    pub edge_search_px: usize,
    /// Half-length of the boundary strip along f, as a multiple of the finger
    /// width w: the finger's own width either way, for where it may land. (default: 1.0)
    pub boundary_half_length: f64,
    /// The line fit drops points farther than max(this, 2.5 rms) from a first
    /// fit, and refits (px). (default: 1.5)
    pub line_outlier_px: f64,
    /// Fewest kept boundary points on a side to fit its line. (default: 6)
    pub min_line_points: usize,
    /// theta_r: largest angle between the two boundary lines (deg). (default: 10.0)
    pub parallel_max_deg: f64,
    /// Fig. 3b: largest angle between the closing axis and the normal of the
    /// boundary lines, in the image (deg). (default: 15.0)
    pub axis_max_deg: f64,

    // --- stage 3: the occlusion filter (criterion 2)
    /// How far above the handle the approach sweep starts (m): the pre-grasp stand-off. (default: 0.10)
    pub approach_stroke: f64,
    /// Points the swept fingers and palm may hold and still count as free. (default: 4)
    pub occlusion_noise_points: usize,

    // --- ranking, f_c = w1 a_b + w2 a_axis + w3 c_z (the paper gives no values)
    /// The paper gives no weights. The defaults are the best success@1 of
    /// `edgegrasp sweep` (11 steps) pooled over `clutter_packed` and
    /// `single_objects` (53 of 80 frames against 51 for equal weights, within
    /// noise): the closing axis square to the lines matters most, depth least.
    ///
    /// w1: weight of a_b = 1 - |u+ . u-|. (default: 0.2)
    pub w1: f64,
    /// w2: weight of a_axis = |a . u_mean|. (default: 0.7)
    pub w2: f64,
    /// w3: weight of c_z, the handle's depth normalised over the frame. (default: 0.1)
    pub w3: f64,
    /// c_z is normalised over max(z_max - z_min, this) (m), so handles at one
    /// depth are not ranked by millimetres of noise. (default: 0.05)
    pub c_z_min_range: f64,
    /// Costs this close are equally good by the paper's measure; among them the
    /// handle nearer its segment's centroid (the object's middle) ranks first.
    /// A line fitted over the boundary strip (4 cm, about 35 px at 0.6 m) on
    /// a noisy sensor has a direction noise near 3 deg: sin 3 deg x w2 (0.7)
    /// = 0.037. (default: 0.04)
    pub cost_resolution: f64,
    /// A handle on the same segment as a better one, its centre within this (m) ...
    /// (default: 0.02, the finger width)
    pub duplicate_distance: f64,
    /// ... and its closing axis within this (deg), nearly duplicates it and gets no rank. (default: 10)
    pub duplicate_angle_deg: f64,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        DetectorConfig {
            stages: Stages::default(),
            roi: None,
            normal_radius: 0.01,
            normal_max_radius_px: 8,
            discontinuity_ratio: 0.02,
            edge_normal_error_deg: 1.0,
            smoothness_deg: 4.0,
            curvature_threshold: 0.05,
            min_segment_points: 60,
            plane_tolerance: 0.003,
            pca_ambiguous_ratio: 0.7,
            centres_per_axis: 3,
            gap_margin: 0.004,
            opening_clearance: 0.002,
            gap_noise_points: 4,
            min_grasp_depth: 0.008,
            depth_step: 0.01,
            widest_margin: 0.005,
            max_unseen_fraction: 0.25,
            unseen_margin: 0.01,
            support_distance: 0.01,
            support_iterations: 200,
            support_seed: 1,
            support_min_fraction: 0.2,
            support_clearance: 0.003,
            min_object_height: 0.01,
            max_object_length: 0.25,
            structure_join_distance: 0.01,
            canny_sigma: 1.0,
            canny_low: 40.0,
            canny_high: 100.0,
            depth_edge_ratio: 0.02,
            curvature_edge_threshold: 0.06,
            edge_radius_px: 2,
            edge_search_px: 8,
            boundary_half_length: 1.0,
            line_outlier_px: 1.5,
            min_line_points: 6,
            parallel_max_deg: 10.0,
            axis_max_deg: 15.0,
            approach_stroke: 0.10,
            occlusion_noise_points: 4,
            w1: 0.2,
            w2: 0.7,
            w3: 0.1,
            c_z_min_range: 0.05,
            cost_resolution: 0.04,
            duplicate_distance: 0.02,
            duplicate_angle_deg: 10.0,
        }
    }
}

impl DetectorConfig {
    /// Reads a TOML config; missing fields take their defaults, unknown ones are errors.
    pub fn from_file(path: &Path) -> Result<DetectorConfig> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| Error::input(path, format!("cannot read: {e}")))?;
        Self::from_toml(&text).map_err(|m| Error::input(path, m))
    }

    /// A config from TOML text, checked as [`DetectorConfig::from_file`] does.
    pub fn from_toml(text: &str) -> Result<DetectorConfig, String> {
        let config: DetectorConfig =
            toml::from_str(text).map_err(|e| crate::gripper::one_line(&e.to_string()))?;
        config.validate()?;
        Ok(config)
    }

    pub fn validate(&self) -> Result<(), String> {
        if let Some(roi) = &self.roi {
            let ok = (0..3).all(|k| {
                roi.min[k].is_finite() && roi.max[k].is_finite() && roi.min[k] < roi.max[k]
            });
            if !ok {
                return Err(format!(
                    "roi: min {:?} must be finite and below max {:?} on every axis",
                    roi.min, roi.max
                ));
            }
        }
        let positive = [
            ("discontinuity_ratio", self.discontinuity_ratio as f64),
            ("smoothness_deg", self.smoothness_deg as f64),
            ("edge_normal_error_deg", self.edge_normal_error_deg as f64),
            ("curvature_threshold", self.curvature_threshold as f64),
            ("canny_sigma", self.canny_sigma as f64),
            ("depth_edge_ratio", self.depth_edge_ratio as f64),
            ("boundary_half_length", self.boundary_half_length),
            ("line_outlier_px", self.line_outlier_px),
            ("parallel_max_deg", self.parallel_max_deg),
            ("axis_max_deg", self.axis_max_deg),
            ("support_distance", self.support_distance),
            ("max_object_length", self.max_object_length),
            ("depth_step", self.depth_step),
            ("structure_join_distance", self.structure_join_distance),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("{name} must be positive, got {v}"));
            }
        }
        let non_negative = [
            ("gap_margin", self.gap_margin),
            ("opening_clearance", self.opening_clearance),
            ("plane_tolerance", self.plane_tolerance),
            ("min_grasp_depth", self.min_grasp_depth),
            ("widest_margin", self.widest_margin),
            ("max_unseen_fraction", self.max_unseen_fraction),
            ("unseen_margin", self.unseen_margin),
            ("support_clearance", self.support_clearance),
            ("min_object_height", self.min_object_height),
            ("support_min_fraction", self.support_min_fraction),
            ("approach_stroke", self.approach_stroke),
            ("w1", self.w1),
            ("w2", self.w2),
            ("w3", self.w3),
            ("c_z_min_range", self.c_z_min_range),
            ("duplicate_distance", self.duplicate_distance),
            ("duplicate_angle_deg", self.duplicate_angle_deg),
            ("canny_low", self.canny_low as f64),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("{name} must be >= 0, got {v}"));
            }
        }
        if !(self.pca_ambiguous_ratio.is_finite()
            && (0.0..=1.0).contains(&self.pca_ambiguous_ratio))
        {
            return Err(format!(
                "pca_ambiguous_ratio must be in [0, 1], got {}",
                self.pca_ambiguous_ratio
            ));
        }
        if !(self.cost_resolution.is_finite() && self.cost_resolution > 0.0) {
            return Err(format!(
                "cost_resolution must be positive, got {}",
                self.cost_resolution
            ));
        }
        if self.canny_high < self.canny_low {
            return Err("canny_high must be >= canny_low".into());
        }
        if !(self.normal_radius.is_finite()
            && self.normal_radius > 0.0
            && (2..=20).contains(&self.normal_max_radius_px))
        {
            return Err(
                "normal_radius must be positive and normal_max_radius_px within 2..=20".into(),
            );
        }
        if self.centres_per_axis == 0 || self.min_line_points < 2 {
            return Err("centres_per_axis must be >= 1 and min_line_points >= 2".into());
        }
        Ok(())
    }
}
