//! `report.md`: the paper's Table 1 (per object) and Table 2 (by stage) with
//! this run's numbers and intervals beside the paper's, and the outcomes.

use super::metrics::Rate;
use super::summary::{CandidateRow, Summary};

/// The paper's Table 1: precision (%) per object after the first stage, after
/// the parallel-line test, and overall; keyed by our analogue's name.
pub const PAPER_TABLE_1: [(&str, &str, [u32; 3]); 10] = [
    ("toothpaste_box", "Toothpaste", [86, 94, 96]),
    ("cup_with_handle", "Cup", [85, 90, 91]),
    ("soap_bar", "Dove Soap", [88, 94, 96]),
    ("glue_bottle", "Fevicol", [86, 94, 95]),
    ("battery", "Battery", [88, 93, 95]),
    ("binder_clip", "Clips", [75, 83, 86]),
    ("cleaning_brush", "CleaningBrush", [94, 96, 100]),
    ("bottle_brush", "SproutBrush", [80, 90, 92]),
    ("coffee_jar", "Devi Coffee", [82, 92, 95]),
    ("tissue_pack", "Tissue Paper", [86, 93, 95]),
];
/// Table 1's total row, and Table 2's clutter figures (first stage, overall).
pub const PAPER_TOTAL: [u32; 3] = [85, 92, 94];
pub const PAPER_CLUTTER: [u32; 2] = [82, 93];
/// The paper's Table 2 for Pas & Platt: hypotheses and overall, single
/// objects, then clutter.
pub const PAPER_PAS_PLATT: [u32; 4] = [73, 88, 51, 73];

fn pct(r: Option<&Rate>) -> String {
    r.map_or("-".into(), Rate::to_string)
}

pub fn report_md(s: &Summary) -> String {
    use crate::baselines::DetectorKind;
    let detector = match s.detector {
        DetectorKind::Edge => "edge (Kundu & Kumar, the paper)".to_string(),
        DetectorKind::PasPlatt => {
            "pas_platt (Pas & Platt ISRR 2015, the paper's baseline)".to_string()
        }
        DetectorKind::External => format!("`{}` (external)", s.detector_label()),
    };
    let mut md = format!(
        "# edgegrasp evaluation: `{}`\n\n{} scenes ({} without any hypothesis), {} stage-1 hypotheses, edgegrasp {}, detector {detector} (config sha256 {}).\n\
         Precision = analytic labels (true shapes); success = MuJoCo trials ({} ms steps). Intervals: Wilson 95 %.\n\n",
        s.suite,
        s.scenes,
        s.frames_without_hypotheses,
        s.candidates,
        s.version,
        s.detector_config_sha256.get(..12).unwrap_or("-"),
        1e3 * s.trial_timestep_s
    );
    md.push_str("## Precision by stage (the paper's Table 2)\n\n| stage | this run | paper, single objects | paper, clutter |\n|---|---|---|---|\n");
    let rows = match s.detector {
        DetectorKind::Edge => [
            (
                "hypotheses (stage 1: gap)",
                "stage1",
                Some(PAPER_TOTAL[0]),
                Some(PAPER_CLUTTER[0]),
            ),
            (
                "after parallel lines (stage 2)",
                "stage2",
                Some(PAPER_TOTAL[1]),
                None,
            ),
            (
                "overall (stage 3: occlusion)",
                "stage3",
                Some(PAPER_TOTAL[2]),
                Some(PAPER_CLUTTER[1]),
            ),
        ],
        // The paper's figures for Pas & Platt: hypotheses, and overall after
        // their SVM, which is not run here (stage 3 is their handle step).
        DetectorKind::PasPlatt => [
            (
                "hypotheses (stage 1: hand search)",
                "stage1",
                Some(PAPER_PAS_PLATT[0]),
                Some(PAPER_PAS_PLATT[2]),
            ),
            ("full antipodal (stage 2)", "stage2", None, None),
            (
                "handles (stage 3); paper: overall after their SVM",
                "stage3",
                Some(PAPER_PAS_PLATT[1]),
                Some(PAPER_PAS_PLATT[3]),
            ),
        ],
        // Its own stages, as its replies name them (all 3 unless it says).
        DetectorKind::External => [
            ("stage 1 (the detector's own)", "stage1", None, None),
            ("stage 2 (the detector's own)", "stage2", None, None),
            ("final grasps (stage 3)", "stage3", None, None),
        ],
    };
    for (name, key, single, clutter) in rows {
        let show = |v: Option<u32>| v.map_or("-".into(), |v| format!("{v} %"));
        md.push_str(&format!(
            "| {name} | {} | {} | {} |\n",
            pct(s.precision.get(key)),
            show(single),
            show(clutter)
        ));
    }
    if !s.per_object.is_empty() {
        md.push_str("\n## Per object, single-object scenes (precision: the paper's Table 1)\n\n| object (paper's) | first stage | after parallel | overall | paper | coverage | success@1 |\n|---|---|---|---|---|---|---|\n");
        for (name, table) in &s.per_object {
            let paper = PAPER_TABLE_1.iter().find(|p| p.0 == name);
            md.push_str(&format!(
                "| {name} ({}) | {} | {} | {} | {} | {} | {} |\n",
                paper.map_or("-", |p| p.1),
                pct(table.get("stage1")),
                pct(table.get("stage2")),
                pct(table.get("stage3")),
                paper.map_or("-".into(), |p| format!(
                    "{} / {} / {} %",
                    p.2[0], p.2[1], p.2[2]
                )),
                pct(table.get("coverage")),
                pct(table.get("at1")),
            ));
        }
    }
    md.push_str("\n## Success in physics\n\n| metric | this run |\n|---|---|\n");
    for (key, what) in [
        ("at1", "success@1 (top-ranked handle of each frame)"),
        ("at5", "success@5 (top five, pooled)"),
        ("all", "every hypothesis"),
    ] {
        md.push_str(&format!("| {what} | {} |\n", pct(s.success.get(key))));
    }
    md.push_str(&format!(
        "| coverage (frames with a valid handle) | {} |\n\nsuccess@1 counts every frame: a frame without a valid handle is a failed pick.\n",
        s.coverage
    ));
    md.push_str("\nThe paper reports a success rate of about 95 % (real robot, its own objects).\n\n## Trial outcomes\n\n| outcome | trials | share |\n|---|---|---|\n");
    let total: usize = s.outcomes.values().sum();
    for (k, v) in &s.outcomes {
        md.push_str(&format!(
            "| {k} | {v} | {:.1} % |\n",
            100.0 * *v as f64 / total.max(1) as f64
        ));
    }
    md.push_str("\n## Timing (ms, wall)\n\n| step | median | p95 |\n|---|---|---|\n");
    for (k, t) in &s.timing_ms {
        md.push_str(&format!("| {k} | {:.1} | {:.1} |\n", t.median, t.p95));
    }
    for c in &s.crashed {
        md.push_str(&format!("\ncrashed: {c}\n"));
    }
    md
}

/// How deep the open hand enters what it collides with, for the stage-3
/// survivors labelled `collision`: a graze of a millimetre is within what
/// one frame resolves (a pixel is about 1 mm at half a metre), a centimetre
/// is a detector error. Empty when there is none.
fn collision_depths(rows: &[CandidateRow]) -> String {
    let depths: Vec<f64> = rows
        .iter()
        .filter(|r| r.stage >= 3)
        .filter_map(|r| r.collision_depth)
        .collect();
    if depths.is_empty() {
        return String::new();
    }
    let within = |lo: f64, hi: f64| depths.iter().filter(|&&d| d >= lo && d < hi).count();
    format!(
        "\nCollisions after stage 3 by how deep the open hand enters: under 1 mm {}, 1-3 mm {}, 3-10 mm {}, 10 mm or more {} (of {}).\n",
        within(0.0, 0.001),
        within(0.001, 0.003),
        within(0.003, 0.01),
        within(0.01, f64::INFINITY),
        depths.len()
    )
}

/// Where the losses are, stage by stage, so the next one to attack can be
/// read off one run: false hypotheses by label reason, failed trials by
/// outcome, approaches from above against from the side.
pub fn failure_breakdown(rows: &[CandidateRow]) -> String {
    use std::collections::BTreeMap;
    let mut md = String::from("\n## Failure breakdown\n");
    let count = |it: &mut dyn Iterator<Item = String>| {
        let mut m: BTreeMap<String, usize> = BTreeMap::new();
        it.for_each(|k| *m.entry(k).or_insert(0) += 1);
        m.iter()
            .map(|(k, v)| format!("{k} {v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    // A collision names the hand's part and what it meets (palm:target ...).
    let reason = |r: &CandidateRow| match r.collision_with.as_str() {
        "" => r.label_reason.clone(),
        with => format!("{} ({with})", r.label_reason),
    };
    // 45 degrees from straight down separates "from above" from "from the side".
    let from_above = |r: &CandidateRow| r.approach_down >= std::f64::consts::FRAC_1_SQRT_2;
    md.push_str("\n| after stage | hypotheses | false, by label reason | failed trials, by outcome | from above: precision, success | from the side: precision, success |\n|---|---|---|---|---|---|\n");
    for stage in 1..=3u8 {
        let kept: Vec<&CandidateRow> = rows.iter().filter(|r| r.stage >= stage).collect();
        let share = |pick: &dyn Fn(&CandidateRow) -> bool| {
            let part: Vec<&&CandidateRow> = kept.iter().filter(|r| pick(r)).collect();
            let n = part.len() as u64;
            let rate = |k: usize| super::metrics::wilson(k as u64, n);
            format!(
                "n = {n}: {:.0} %, {:.0} %",
                100.0 * rate(part.iter().filter(|r| r.label == 1).count()).rate,
                100.0 * rate(part.iter().filter(|r| r.success == 1).count()).rate
            )
        };
        md.push_str(&format!(
            "| {stage} | {} | {} | {} | {} | {} |\n",
            kept.len(),
            count(&mut kept.iter().filter(|r| r.label == 0).map(|r| reason(r))),
            count(
                &mut kept
                    .iter()
                    .filter(|r| r.success == 0)
                    .map(|r| r.outcome.as_str().to_string())
            ),
            share(&|r| from_above(r)),
            share(&|r| !from_above(r)),
        ));
    }
    md.push_str(&collision_depths(rows));
    md.push_str("\nGrasp depth and width of the stage-3 survivors, by trial outcome: `plots/depth_width.png`.\n");
    md
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rows(csv: &str) -> Vec<CandidateRow> {
        csv::Reader::from_reader(csv.as_bytes())
            .deserialize()
            .collect::<std::result::Result<_, _>>()
            .unwrap()
    }

    #[test]
    fn collisions_after_stage_3_are_counted_by_depth() {
        let head = "scene,object,candidate,stage,pass_parallel,pass_occlusion,rank,duplicate_of,segment,centre_offset,cost,a_b,a_axis,center_x,center_y,c_z,closing_x,closing_y,closing_z,width,grasp_depth,approach_down,label,label_reason,collision_with,collision_depth,outcome,success,trial_ms\n";
        let row = |stage: u8, depth: &str| {
            format!(
                "0,box,0,{stage},1,1,,,0,0,,,,0,0,0.5,1,0,0,0.05,0.02,1,0,collision,finger:other,{depth},success,1,2000\n"
            )
        };
        let csv = [
            row(3, "0.0004"),
            row(3, "0.0009"),
            row(3, "0.002"),
            row(3, "0.02"),
            row(2, "0.0005"),
        ]
        .concat();
        let line = collision_depths(&rows(&(head.to_string() + &csv)));
        assert!(
            line.contains("under 1 mm 2, 1-3 mm 1, 3-10 mm 0, 10 mm or more 1 (of 4)"),
            "{line}"
        );
        // Files written before the column have no depths: no line.
        let old = head.replace(",collision_depth", "") + &row(3, "").replace("other,,", "other,");
        assert_eq!(collision_depths(&rows(&old)), "");
    }
}
