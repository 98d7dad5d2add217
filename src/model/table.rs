//! Time tables read from CSV files: a drive's `t,angle`
//! (MULTIBODY.md, `law = "table"`) and a body load's
//! `t,fx,fy,fz,mx,my,mz` factors. Values are linear between rows and the
//! last row is held after the last time.

/// Columns of values against increasing times.
#[derive(Clone, Debug, PartialEq)]
pub struct TimeTable {
    /// Times [s], increasing, the first at or before 0.
    t: Vec<f64>,
    /// Per row, the values of the columns after `t`.
    rows: Vec<Vec<f64>>,
}

impl TimeTable {
    /// Parse CSV `text` with the columns `names` (the first is the time);
    /// a first line starting with `t` is a header. The error says which
    /// line is wrong, in `file`'s terms.
    pub fn parse(text: &str, file: &str, names: &[&str]) -> Result<Self, String> {
        let (mut t, mut rows) = (Vec::new(), Vec::new());
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || (n == 0 && line.starts_with('t')) {
                continue;
            }
            let vals: Vec<f64> = line.split(',').map(|v| v.trim().parse::<f64>().unwrap_or(f64::NAN)).collect();
            if vals.len() != names.len() || vals.iter().any(|v| !v.is_finite()) {
                return Err(format!(
                    "{file}:{}: expected {} numbers {}, got '{line}'",
                    n + 1,
                    names.len(),
                    names.join(",")
                ));
            }
            if t.last().is_some_and(|&l: &f64| vals[0] <= l) {
                return Err(format!("{file}:{}: the times must increase", n + 1));
            }
            t.push(vals[0]);
            rows.push(vals[1..].to_vec());
        }
        if t.len() < 2 || t[0] > 0.0 {
            return Err(format!("{file}: needs at least two rows, the first at t <= 0"));
        }
        Ok(Self { t, rows })
    }

    /// Column `c`'s value and slope at `t` (linear between rows; before the
    /// first row the first segment's line, after the last the last value
    /// with slope 0).
    pub fn at(&self, t: f64, c: usize) -> (f64, f64) {
        let last = self.t.len() - 1;
        if t >= self.t[last] {
            return (self.rows[last][c], 0.0);
        }
        let i = self.t.partition_point(|&x| x <= t).max(1) - 1;
        let slope = (self.rows[i + 1][c] - self.rows[i][c]) / (self.t[i + 1] - self.t[i]);
        (self.rows[i][c] + slope * (t - self.t[i]), slope)
    }

    /// The largest `|slope|` of column `c` over `[0, until]` (the segments
    /// that start before `until`).
    pub fn max_slope(&self, c: usize, until: f64) -> f64 {
        (1..self.t.len())
            .filter(|&i| self.t[i - 1] < until)
            .map(|i| ((self.rows[i][c] - self.rows[i - 1][c]) / (self.t[i] - self.t[i - 1])).abs())
            .fold(0.0, f64::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn linear_between_rows_and_the_last_row_held() {
        let tab = TimeTable::parse("t,a,b\n0,0,1\n1,2,1\n3,2,5\n", "f.csv", &["t", "a", "b"]).expect("table");
        assert_eq!(tab.at(0.5, 0), (1.0, 2.0));
        assert_eq!(tab.at(2.0, 1), (3.0, 2.0));
        assert_eq!(tab.at(7.0, 1), (5.0, 0.0));
        let e = TimeTable::parse("0,1\n0,2\n", "f.csv", &["t", "a"]).unwrap_err();
        assert!(e.contains("f.csv:2") && e.contains("increase"), "{e}");
        let e = TimeTable::parse("0,1,2\n", "f.csv", &["t", "a"]).unwrap_err();
        assert!(e.contains("f.csv:1") && e.contains("expected 2 numbers t,a"), "{e}");
        assert!(TimeTable::parse("0.5,1\n1,2\n", "f.csv", &["t", "a"]).is_err());
    }
}
