//! `sweep.png`: the sweep's `plot` value over its swept keys.
//!
//! A grid with one varying key (more than one value) is a line plot of the value against the
//! key, a grid with two varying keys a colour map over them ([`render_grid_map`]; grey where
//! a point has no value: not elliptic, not propagating, failed, or not run yet). Other
//! designs, and grids of three or more varying keys, get no picture: sweep.csv has every
//! point.

use super::{LoadedSweep, PointResult};
use crate::io::plot::{render_grid_map, render_line_plot, GridMap, LinePlot, Series};
use crate::studies::StudyError;
use std::path::Path;

/// What `plot` names, for the picture's title.
fn quantity(plot: &str) -> &str {
    match plot {
        "ratio" => "CV_x / CV_y",
        "cv_x" => "CV_x",
        "cv_y" => "CV_y",
        other => other,
    }
}

/// Draws the picture into `path` if the design has one; returns the line that says what was
/// done.
///
/// # Errors
/// The picture cannot be drawn or written.
pub fn write(
    sweep: &LoadedSweep,
    found: &[Option<PointResult>],
    path: &Path,
) -> Result<String, StudyError> {
    let file = &sweep.file;
    let values: Vec<f64> = found
        .iter()
        .map(|r| {
            r.as_ref()
                .and_then(|r| r.value(&file.plot, &file.record))
                .unwrap_or(f64::NAN)
        })
        .collect();
    let axes = super::design::grid_axes(file.design, &file.parameter).unwrap_or_default();
    let varying: Vec<usize> = (0..axes.len()).filter(|&d| axes[d].len() > 1).collect();
    let none = |why: &str| {
        Ok(format!(
            "sweep: no picture ({why}); every point is in sweep.csv"
        ))
    };
    if axes.is_empty() || varying.is_empty() || varying.len() > 2 {
        return none("a picture needs a grid design with one or two varying keys");
    }
    if !values.iter().any(|v| v.is_finite()) {
        return none(&format!("no point has a value of {} yet", file.plot));
    }
    let title = format!("{} over the sweep", quantity(&file.plot));
    let canvas = match *varying.as_slice() {
        [] => return none("no key varies"),
        [d] => {
            // With the other keys fixed, the point index runs along this key.
            let points: Vec<[f64; 2]> =
                axes[d].iter().zip(&values).map(|(&a, &v)| [a, v]).collect();
            let series = [Series {
                label: quantity(&file.plot),
                points: &points,
                colour: None,
                markers: true,
            }];
            render_line_plot(&LinePlot {
                title: &format!("{title} (gaps: no value)"),
                x_label: &file.parameter[d].key,
                y_label: quantity(&file.plot),
                series: &series,
                x_range: None,
                y_range: None,
                equal_aspect: false,
                legend: None,
                size: [640, 400],
            })
        }
        [a, b, ..] => render_grid_map(&GridMap {
            quantity: quantity(&file.plot),
            x_name: &file.parameter[a].key,
            x: &axes[a],
            y_name: &file.parameter[b].key,
            y: &axes[b],
            values: &values,
            markers: &[],
            width: 480,
        }),
    };
    canvas
        .and_then(|c| c.save(path))
        .map_err(|e| StudyError::output(path, e))?;
    Ok(format!("sweep: picture -> {}", path.display()))
}
