//! `plots/`: precision and success after each stage with their intervals, and
//! the trial outcomes of each stage's survivors as stacked bars.

use super::compare::ComparedMetric;
use super::metrics::{Rate, wilson};
use super::summary::CandidateRow;
use crate::error::{Error, Result};
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};
use std::sync::Once;

const W: u32 = 800;
const H: u32 = 500;

fn font() {
    static REGISTER: Once = Once::new();
    REGISTER.call_once(|| {
        let bytes: &'static [u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");
        assert!(
            plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok(),
            "the bundled font parses"
        );
    });
}

fn err<E: std::fmt::Display>(e: E) -> Error {
    Error::Output(format!("plot: {e}"))
}

fn png(buf: &[u8]) -> Result<Vec<u8>> {
    crate::sensor::frame::encode_rgb_png(buf, W, H)
}

fn survivors(rows: &[CandidateRow], stage: u8) -> Vec<&CandidateRow> {
    rows.iter().filter(|r| r.stage >= stage).collect()
}

/// Precision (labels) and success (trials) of the hypotheses that passed each stage.
pub fn stages_plot(rows: &[CandidateRow]) -> Result<Vec<u8>> {
    font();
    let mut buf = vec![0u8; (3 * W * H) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = percent_chart(
            &root,
            ("Precision and success after each stage (Wilson 95 %)", 22),
            3,
            100.0,
        )?;
        let names = ["1: gap", "2: + parallel", "3: + occlusion"];
        for (k, name) in names.iter().enumerate() {
            let kept = survivors(rows, k as u8 + 1);
            let n = kept.len() as u64;
            let bars = [
                (
                    wilson(kept.iter().filter(|r| r.label == 1).count() as u64, n),
                    BLUE,
                    -0.2,
                ),
                (
                    wilson(kept.iter().filter(|r| r.success == 1).count() as u64, n),
                    RED,
                    0.2,
                ),
            ];
            for (rate, colour, dx) in bars {
                bar(&mut chart, k as f64 + 0.5 + dx, &rate, colour)?;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{name} (n = {n})"),
                    (k as f64 + 0.12, -4.0),
                    ("sans-serif", 16),
                )))
                .map_err(err)?;
        }
        chart
            .draw_series([
                Rectangle::new([(2.2, 95.0), (2.3, 99.0)], BLUE.mix(0.6).filled()),
                Rectangle::new([(2.2, 88.0), (2.3, 92.0)], RED.mix(0.6).filled()),
            ])
            .map_err(err)?;
        chart
            .draw_series([
                Text::new(
                    "precision (analytic label)",
                    (2.33, 99.0),
                    ("sans-serif", 15),
                ),
                Text::new("success (physics trial)", (2.33, 92.0), ("sans-serif", 15)),
            ])
            .map_err(err)?;
        root.present().map_err(err)?;
    }
    png(&buf)
}

type Chart<'a, 'b> = ChartContext<
    'a,
    BitMapBackend<'b>,
    Cartesian2d<plotters::coord::types::RangedCoordf64, plotters::coord::types::RangedCoordf64>,
>;

/// A chart of `groups` metrics side by side on a 0-`top` % axis, with a
/// caption of that size (px).
fn percent_chart<'a, 'b>(
    root: &'a DrawingArea<BitMapBackend<'b>, plotters::coord::Shift>,
    (caption, px): (&str, u32),
    groups: usize,
    top: f64,
) -> Result<Chart<'a, 'b>> {
    let mut chart = ChartBuilder::on(root)
        .caption(caption, ("sans-serif", px))
        .margin(16)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0f64..groups.max(1) as f64, 0.0f64..top)
        .map_err(err)?;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels(0)
        .y_desc("%")
        .draw()
        .map_err(err)?;
    Ok(chart)
}

/// Sans-serif of `size` px, centred on its position, top down.
fn centred(size: u32) -> TextStyle<'static> {
    ("sans-serif", size)
        .into_text_style(&(W, H))
        .pos(Pos::new(HPos::Center, VPos::Top))
}

/// A bar of a rate (%) at x, 0.34 wide, with its interval.
fn bar(chart: &mut Chart, x: f64, rate: &Rate, colour: RGBColor) -> Result<()> {
    chart
        .draw_series(std::iter::once(Rectangle::new(
            [(x - 0.17, 0.0), (x + 0.17, 100.0 * rate.rate)],
            colour.mix(0.6).filled(),
        )))
        .map_err(err)?;
    chart
        .draw_series(std::iter::once(ErrorBar::new_vertical(
            x,
            100.0 * rate.lo,
            100.0 * rate.rate,
            100.0 * rate.hi,
            BLACK.stroke_width(2),
            12,
        )))
        .map_err(err)?;
    Ok(())
}

/// `compare.png`: each compared metric for run A (blue) and B (red) with its
/// interval, and the paper's figure for each as a black tick where it gives one.
pub fn compare_plot(rows: &[ComparedMetric], a: &str, b: &str) -> Result<Vec<u8>> {
    font();
    let mut buf = vec![0u8; (3 * W * H) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = percent_chart(
            &root,
            (
                &format!("A = {a} (blue), B = {b} (red); Wilson 95 %; ticks: the paper"),
                20,
            ),
            rows.len(),
            105.0,
        )?;
        for (k, r) in rows.iter().enumerate() {
            for (rate, paper, colour, dx) in
                [(&r.a, r.paper_a, BLUE, -0.2), (&r.b, r.paper_b, RED, 0.2)]
            {
                let x = k as f64 + 0.5 + dx;
                // A rate of nothing measured is no bar, only its n.
                if rate.n > 0 {
                    bar(&mut chart, x, rate, colour)?;
                }
                if let Some(p) = paper {
                    chart
                        .draw_series(std::iter::once(PathElement::new(
                            vec![(x - 0.19, p as f64), (x + 0.19, p as f64)],
                            BLACK.stroke_width(3),
                        )))
                        .map_err(err)?;
                }
                chart
                    .draw_series(std::iter::once(Text::new(
                        format!("n = {}", rate.n),
                        (
                            x,
                            100.0 * rate.rate.max(rate.hi * f64::from(rate.n > 0)) + 1.0,
                        ),
                        centred(12).pos(Pos::new(HPos::Center, VPos::Bottom)),
                    )))
                    .map_err(err)?;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    r.metric.clone(),
                    (k as f64 + 0.5, -2.0),
                    centred(13),
                )))
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    png(&buf)
}

/// Trial outcomes of each stage's survivors, stacked (share of the survivors).
pub fn outcomes_plot(rows: &[CandidateRow]) -> Result<Vec<u8>> {
    use super::super::sim::trial::Outcome::*;
    font();
    let classes = [
        (Success, "success", RGBColor(60, 170, 80)),
        (Slipped, "slipped", RGBColor(240, 170, 40)),
        (NoContact, "no_contact", RGBColor(150, 150, 150)),
        (
            ApproachCollision,
            "approach_collision",
            RGBColor(200, 80, 60),
        ),
        (
            PregraspCollision,
            "pregrasp_collision",
            RGBColor(120, 40, 120),
        ),
        (WrongObject, "wrong_object", RGBColor(60, 120, 200)),
        (Unstable, "unstable", RGBColor(0, 0, 0)),
    ];
    let mut buf = vec![0u8; (3 * W * H) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = ChartBuilder::on(&root)
            .caption(
                "Trial outcomes of each stage's survivors",
                ("sans-serif", 22),
            )
            .margin(16)
            .x_label_area_size(40)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0f64..4.2, 0.0f64..100.0)
            .map_err(err)?;
        chart
            .configure_mesh()
            .disable_x_mesh()
            .x_labels(0)
            .y_desc("% of the stage's hypotheses")
            .draw()
            .map_err(err)?;
        for (k, name) in ["1: gap", "2: + parallel", "3: + occlusion"]
            .iter()
            .enumerate()
        {
            let kept = survivors(rows, k as u8 + 1);
            let n = kept.len().max(1) as f64;
            let mut base = 0.0;
            for (class, _, colour) in &classes {
                let share = 100.0 * kept.iter().filter(|r| r.outcome == *class).count() as f64 / n;
                let x = k as f64 + 0.5;
                chart
                    .draw_series(std::iter::once(Rectangle::new(
                        [(x - 0.3, base), (x + 0.3, base + share)],
                        colour.filled(),
                    )))
                    .map_err(err)?;
                base += share;
            }
            chart
                .draw_series(std::iter::once(Text::new(
                    format!("{name} (n = {})", kept.len()),
                    (k as f64 + 0.15, -4.0),
                    ("sans-serif", 16),
                )))
                .map_err(err)?;
        }
        for (i, (_, label, colour)) in classes.iter().enumerate() {
            let y = 96.0 - 6.0 * i as f64;
            chart
                .draw_series(std::iter::once(Rectangle::new(
                    [(3.15, y - 3.0), (3.25, y + 1.0)],
                    colour.filled(),
                )))
                .map_err(err)?;
            chart
                .draw_series(std::iter::once(Text::new(
                    label.to_string(),
                    (3.3, y + 1.5),
                    ("sans-serif", 14),
                )))
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    png(&buf)
}

/// Histograms of grasp depth and width (mm) of the stage-3 survivors:
/// successful trials in green, failed ones stacked above in red.
pub fn depth_width_plot(rows: &[CandidateRow]) -> Result<Vec<u8>> {
    font();
    let kept = survivors(rows, 3);
    let mut buf = vec![0u8; (3 * W * H) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let panels = root.split_evenly((1, 2));
        type Quantity = fn(&CandidateRow) -> f64;
        let quantities: [(&str, Quantity, f64); 2] = [
            ("grasp depth (mm)", |r| 1e3 * r.grasp_depth, 60.0),
            ("width along a (mm)", |r| 1e3 * r.width, 100.0),
        ];
        for (panel, (name, value, max)) in panels.iter().zip(quantities) {
            let bins = 20usize;
            let step = max / bins as f64;
            let mut counts = vec![[0u32; 2]; bins];
            for r in &kept {
                let k = ((value(r) / step).max(0.0) as usize).min(bins - 1);
                counts[k][usize::from(r.success == 0)] += 1;
            }
            let top = counts.iter().map(|c| c[0] + c[1]).max().unwrap_or(0).max(1) as f64;
            let mut chart = ChartBuilder::on(panel)
                .caption(format!("stage-3 survivors: {name}"), ("sans-serif", 18))
                .margin(12)
                .x_label_area_size(36)
                .y_label_area_size(40)
                .build_cartesian_2d(0.0f64..max, 0.0f64..top * 1.1)
                .map_err(err)?;
            chart
                .configure_mesh()
                .x_desc(name)
                .y_desc("handles")
                .draw()
                .map_err(err)?;
            for (k, c) in counts.iter().enumerate() {
                let x0 = k as f64 * step;
                let (ok, bad) = (c[0] as f64, c[1] as f64);
                chart
                    .draw_series([
                        Rectangle::new([(x0, 0.0), (x0 + step * 0.9, ok)], GREEN.filled()),
                        Rectangle::new([(x0, ok), (x0 + step * 0.9, ok + bad)], RED.filled()),
                    ])
                    .map_err(err)?;
            }
        }
        root.present().map_err(err)?;
    }
    png(&buf)
}

/// `stability.png`: each metric under each seed (a dot with its Wilson
/// interval, seeds side by side), so the spread across seeds can be set
/// against the intervals' width at a glance.
pub fn stability_plot(s: &super::stability::Stability) -> Result<Vec<u8>> {
    font();
    let mut buf = vec![0u8; (3 * W * H) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut buf, (W, H)).into_drawing_area();
        root.fill(&WHITE).map_err(err)?;
        let mut chart = percent_chart(
            &root,
            (
                &format!(
                    "{}: {} seeds, each with its Wilson 95 %",
                    s.suite,
                    s.seeds.len()
                ),
                20,
            ),
            s.metrics.len(),
            105.0,
        )?;
        for (k, m) in s.metrics.iter().enumerate() {
            let seeds = m.rates.len().max(1) as f64;
            for (j, r) in m.rates.iter().enumerate() {
                let x = k as f64 + 0.2 + 0.6 * (j as f64 + 0.5) / seeds;
                chart
                    .draw_series(std::iter::once(ErrorBar::new_vertical(
                        x,
                        100.0 * r.lo,
                        100.0 * r.rate,
                        100.0 * r.hi,
                        BLUE.stroke_width(2),
                        6,
                    )))
                    .map_err(err)?;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![
                        (k as f64 + 0.15, 100.0 * m.mean),
                        (k as f64 + 0.85, 100.0 * m.mean),
                    ],
                    RED.stroke_width(2),
                )))
                .map_err(err)?;
            let label = m
                .metric
                .replace("precision.", "prec. ")
                .replace("success.", "succ. ");
            chart
                .draw_series(std::iter::once(Text::new(
                    label,
                    (k as f64 + 0.5, -2.0),
                    centred(12),
                )))
                .map_err(err)?;
        }
        root.present().map_err(err)?;
    }
    png(&buf)
}
