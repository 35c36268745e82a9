//! Observed activation times for `mefsim fit`, positions in the reference configuration (the
//! tissue's own coordinates, as an optical map registered to the tissue):
//! * a CSV with the header `x,y,t` or `x,y,t,weight`, then one point per line. An empty `t`,
//!   or `nan`, is a missing pixel; a weight is finite and > 0 (default 1). Lines starting
//!   with `#` and blank lines are skipped.
//! * a VTU file ([`crate::io::vtu_read`]: mefsim's, VTK's, ParaView's, meshio's): every point
//!   of a planar mesh (z = 0) with the scalar point array `data_array` (weight 1). NaN, and
//!   the value `data_missing` when given (mefsim's `activation_time` of a run writes −1 for
//!   "not activated"), are missing pixels.

use crate::studies::StudyError;
use std::path::Path;

/// Observed activation times.
#[derive(Debug, Clone, PartialEq)]
pub struct ObservedMap {
    /// Positions of the observed points (missing pixels left out).
    pub points: Vec<[f64; 2]>,
    /// Their activation times.
    pub times: Vec<f64>,
    /// Their weights.
    pub weights: Vec<f64>,
    /// Pixels without a time.
    pub missing: usize,
}

fn bad(path: &Path, line: usize, message: String) -> StudyError {
    StudyError::InputFile {
        path: path.to_path_buf(),
        message: format!("line {line}: {message}"),
    }
}

/// Parses one number of a row; `missing_ok` accepts an empty field or `nan` as NaN.
fn number(
    path: &Path,
    line: usize,
    name: &str,
    field: &str,
    missing_ok: bool,
) -> Result<f64, StudyError> {
    let f = field.trim();
    if missing_ok && (f.is_empty() || f.eq_ignore_ascii_case("nan")) {
        return Ok(f64::NAN);
    }
    match f.parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        _ => Err(bad(
            path,
            line,
            format!("{name} = `{f}` is not a finite number"),
        )),
    }
}

impl ObservedMap {
    /// No points yet.
    fn empty() -> Self {
        Self {
            points: Vec::new(),
            times: Vec::new(),
            weights: Vec::new(),
            missing: 0,
        }
    }

    /// Adds a pixel; a NaN time counts it as missing.
    fn push(&mut self, point: [f64; 2], t: f64, weight: f64) {
        if t.is_nan() {
            self.missing += 1;
        } else {
            self.points.push(point);
            self.times.push(t);
            self.weights.push(weight);
        }
    }

    /// The map, if it has the 3 observed points a fit needs at least.
    fn at_least_three(self, path: &Path) -> Result<Self, StudyError> {
        if self.points.len() < 3 {
            return Err(StudyError::InputFile {
                path: path.to_path_buf(),
                message: format!(
                    "{} observed points: a fit needs at least 3",
                    self.points.len()
                ),
            });
        }
        Ok(self)
    }

    /// Reads `path`.
    ///
    /// # Errors
    /// [`StudyError`] for an unreadable file, another header, a row of the wrong width, a value
    /// that is not a finite number, a weight ≤ 0, or fewer than 3 observed points.
    pub fn read(path: &Path) -> Result<Self, StudyError> {
        let text = std::fs::read_to_string(path).map_err(|source| StudyError::Unreadable {
            path: path.to_path_buf(),
            source,
        })?;
        Self::parse(&text, path)
    }

    /// Parses the text of a data file (`path` names it in errors).
    ///
    /// # Errors
    /// As [`ObservedMap::read`].
    pub fn parse(text: &str, path: &Path) -> Result<Self, StudyError> {
        let mut rows = text
            .lines()
            .enumerate()
            .map(|(k, l)| (k + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let (hl, header) = rows.next().ok_or_else(|| {
            bad(
                path,
                1,
                "no header (expected `x,y,t` or `x,y,t,weight`)".into(),
            )
        })?;
        let columns: Vec<&str> = header.split(',').map(str::trim).collect();
        let weighted = match columns.as_slice() {
            ["x", "y", "t"] => false,
            ["x", "y", "t", "weight"] => true,
            _ => {
                return Err(bad(
                    path,
                    hl,
                    format!("header `{header}`: expected `x,y,t` or `x,y,t,weight`"),
                ));
            }
        };
        let mut map = Self::empty();
        for (line, row) in rows {
            let f: Vec<&str> = row.split(',').collect();
            if f.len() != columns.len() {
                return Err(bad(
                    path,
                    line,
                    format!("{} fields, the header has {}", f.len(), columns.len()),
                ));
            }
            let x = number(path, line, "x", f[0], false)?;
            let y = number(path, line, "y", f[1], false)?;
            let t = number(path, line, "t", f[2], true)?;
            let w = if weighted {
                number(path, line, "weight", f[3], false)?
            } else {
                1.0
            };
            if w <= 0.0 {
                return Err(bad(path, line, format!("weight = {w} must be > 0")));
            }
            map.push([x, y], t, w);
        }
        map.at_least_three(path)
    }

    /// Reads the scalar point array `array` of the VTU file `path`; `missing` (besides NaN)
    /// marks a pixel without a time.
    ///
    /// # Errors
    /// [`StudyError`] for an unreadable or unsupported file, no array of that name (the
    /// file's arrays are listed), an array with more than one component, a point off the
    /// plane z = 0, an infinite value, or fewer than 3 observed points.
    pub fn read_vtu(path: &Path, array: &str, missing: Option<f64>) -> Result<Self, StudyError> {
        let bad = |message: String| StudyError::InputFile {
            path: path.to_path_buf(),
            message,
        };
        let vtu = crate::io::vtu_read::read_point_data(path).map_err(|e| match e {
            crate::io::vtu_read::VtuReadError::Io { source, .. } => StudyError::Unreadable {
                path: path.to_path_buf(),
                source,
            },
            crate::io::vtu_read::VtuReadError::Format { message, .. } => bad(message),
        })?;
        let values = vtu.array(array).ok_or_else(|| {
            let names: Vec<&str> = vtu.arrays.iter().map(|a| a.name.as_str()).collect();
            bad(format!(
                "no point array `{array}` (data_array); the file has: {}",
                if names.is_empty() {
                    "none".to_string()
                } else {
                    names.join(", ")
                }
            ))
        })?;
        if values.components != 1 {
            return Err(bad(format!(
                "point array `{array}` has {} components: data_array names a scalar of activation times",
                values.components
            )));
        }
        let mut map = Self::empty();
        for (k, (p, &t)) in vtu.points.iter().zip(&values.values).enumerate() {
            if p[2] != 0.0 {
                return Err(bad(format!(
                    "point {k} at z = {}: observed data lie on the plane z = 0 of the 2D tissue",
                    p[2]
                )));
            }
            let t = if missing == Some(t) { f64::NAN } else { t };
            if t.is_infinite() {
                return Err(bad(format!("point {k}: `{array}` = {t} is not finite")));
            }
            map.push([p[0], p[1]], t, 1.0);
        }
        map.at_least_three(path)
    }

    /// The earliest and latest observed times.
    pub fn time_span(&self) -> (f64, f64) {
        let lo = self.times.iter().copied().fold(f64::INFINITY, f64::min);
        let hi = self.times.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        (lo, hi)
    }
}

/// The misfit of model times against observed ones with an unknown time offset τ eliminated:
/// τ = Σ w (t_obs − t_model) / Σ w, residuals r = t_obs − t_model − τ, RMS = √(Σ w r² / Σ w).
/// Returns (RMS, τ, residuals).
pub fn misfit(observed: &[f64], model: &[f64], weights: &[f64]) -> (f64, f64, Vec<f64>) {
    let sw: f64 = weights.iter().sum();
    let tau = observed
        .iter()
        .zip(model)
        .zip(weights)
        .map(|((o, m), w)| w * (o - m))
        .sum::<f64>()
        / sw;
    let residuals: Vec<f64> = observed
        .iter()
        .zip(model)
        .map(|(o, m)| o - m - tau)
        .collect();
    let rms = (residuals
        .iter()
        .zip(weights)
        .map(|(r, w)| w * r * r)
        .sum::<f64>()
        / sw)
        .sqrt();
    (rms, tau, residuals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn missing_pixels_and_weights_are_read() {
        let text = "# a map\nx,y,t,weight\n0,0,1.5,2\n1,0,,1\n0,1,nan,1\n1,1,3.0,1\n2,2,4,0.5\n";
        let m = ObservedMap::parse(text, Path::new("d.csv")).unwrap();
        assert_eq!(m.points.len(), 3);
        assert_eq!(m.missing, 2);
        assert_eq!(m.weights, vec![2.0, 1.0, 0.5]);
    }

    #[test]
    fn bad_rows_name_their_line() {
        let p = Path::new("d.csv");
        let e = ObservedMap::parse("x,y,t\n0,0,1\n0,zz,1\n", p)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains("d.csv: line 3: y = `zz` is not a finite number"),
            "{e}"
        );
        let e = ObservedMap::parse("x,y\n", p).unwrap_err().to_string();
        assert!(e.contains("expected `x,y,t`"), "{e}");
        let e = ObservedMap::parse("x,y,t,weight\n0,0,1,-1\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("line 2: weight = -1 must be > 0"), "{e}");
        let e = ObservedMap::parse("x,y,t\n0,0,1\n", p)
            .unwrap_err()
            .to_string();
        assert!(e.contains("a fit needs at least 3"), "{e}");
    }

    #[test]
    fn a_constant_offset_is_eliminated() {
        let obs = [1.0, 2.0, 4.0];
        let model = [11.0, 12.0, 14.0];
        let (rms, tau, r) = misfit(&obs, &model, &[1.0, 1.0, 1.0]);
        assert!(rms < 1e-15 && (tau + 10.0).abs() < 1e-15 && r.iter().all(|x| x.abs() < 1e-15));
        // One point off by 3 with weight 2 of 4: τ moves by 1.5, residuals (−1.5, −1.5, 1.5).
        let (rms, _, _) = misfit(&[1.0, 2.0, 7.0], &[1.0, 2.0, 4.0], &[1.0, 1.0, 2.0]);
        assert!((rms - 1.5).abs() < 1e-12, "{rms}");
    }
}
