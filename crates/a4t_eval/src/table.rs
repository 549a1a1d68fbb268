//! A small generic results table: rows (methods, variants) × optional column groups
//! (regions) × columns (metrics), printed as aligned text for the terminal and written as
//! JSON and Markdown strings (write them with `a4t_io::atomic::write_bytes`; this crate
//! sits on a4t_io's layer and does not depend on it). Formatting is deterministic: fixed decimals per column, a missing
//! value is `—` (JSON `null`).
//!
//! Presets for the A4T paper's layouts: [`Table::depth_table_ii`] (methods × {all,
//! contain, wrap-grasp, support} × {RMSE, REL, MAE, δ1.05, δ1.10, δ1.25}) and
//! [`Table::affordance_table_i`] (variants × {contain, support, wrap-grasp, average} F^w_β).

use crate::EvalError;
use crate::depth::{DepthAccumulator, DepthRegion};
use crate::fmeasure::AffordanceFwAccumulator;
use crate::normals::AngularAccumulator;
use a4t_core::labels::Affordance;
use serde::{Deserialize, Serialize};

/// Text of a missing value.
pub const MISSING: &str = "—";

/// One metric column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Column {
    /// Header text.
    pub name: String,
    /// Decimals printed.
    pub decimals: usize,
}

impl Column {
    /// A column named `name` printed with `decimals` decimals.
    pub fn new(name: &str, decimals: usize) -> Self {
        Self {
            name: name.to_string(),
            decimals,
        }
    }
}

/// One row: a name and one value per (group, column), group-major.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Row {
    /// Row name (method or variant).
    pub name: String,
    /// Values, `values[g * columns.len() + c]`; `None` is missing.
    pub values: Vec<Option<f64>>,
}

/// A results table (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Table {
    /// Caption.
    pub title: String,
    /// Header of the row-name column.
    pub row_label: String,
    /// Column groups (empty: a single ungrouped set of columns).
    pub groups: Vec<String>,
    /// Columns, repeated in every group.
    pub columns: Vec<Column>,
    /// Rows in insertion order.
    pub rows: Vec<Row>,
}

impl Table {
    /// An empty table.
    pub fn new(title: &str, row_label: &str, groups: &[&str], columns: Vec<Column>) -> Self {
        Self {
            title: title.to_string(),
            row_label: row_label.to_string(),
            groups: groups.iter().map(|g| g.to_string()).collect(),
            columns,
            rows: Vec::new(),
        }
    }

    /// Values per row: groups × columns.
    pub fn width(&self) -> usize {
        self.groups.len().max(1) * self.columns.len()
    }

    /// Appends a row; fails unless it has [`Table::width`] values.
    pub fn push_row(&mut self, name: &str, values: Vec<Option<f64>>) -> Result<(), EvalError> {
        if values.len() != self.width() {
            return Err(EvalError::RowLength {
                row: name.to_string(),
                expected: self.width(),
                actual: values.len(),
            });
        }
        self.rows.push(Row {
            name: name.to_string(),
            values,
        });
        Ok(())
    }

    /// The layout of the A4T paper's Table II: methods × regions × depth metrics
    /// (metres to 4 decimals, REL to 4, δ in % to 1).
    pub fn depth_table_ii(title: &str) -> Self {
        let groups: Vec<&str> = DepthRegion::ALL.iter().map(|r| r.name()).collect();
        Self::new(
            title,
            "method",
            &groups,
            vec![
                Column::new("RMSE", 4),
                Column::new("REL", 4),
                Column::new("MAE", 4),
                Column::new("δ1.05", 1),
                Column::new("δ1.10", 1),
                Column::new("δ1.25", 1),
            ],
        )
    }

    /// Appends a method's row to a [`Table::depth_table_ii`] table.
    pub fn push_depth_row(&mut self, name: &str, acc: &DepthAccumulator) -> Result<(), EvalError> {
        let values = DepthRegion::ALL
            .iter()
            .flat_map(|&r| match acc.mean(r) {
                Some(m) => m.values().map(Some),
                None => [None; 6],
            })
            .collect();
        self.push_row(name, values)
    }

    /// The layout of the A4T paper's Table I: variants × {contain, support, wrap-grasp,
    /// average} F^w_β, 3 decimals.
    pub fn affordance_table_i(title: &str) -> Self {
        Self::new(
            title,
            "variant",
            &[],
            ["contain", "support", "wrap-grasp", "average"]
                .iter()
                .map(|n| Column::new(n, 3))
                .collect(),
        )
    }

    /// Appends a variant's row to a [`Table::affordance_table_i`] table.
    pub fn push_affordance_row(
        &mut self,
        name: &str,
        acc: &AffordanceFwAccumulator,
    ) -> Result<(), EvalError> {
        let values = vec![
            acc.class_mean(Affordance::Contain),
            acc.class_mean(Affordance::Support),
            acc.class_mean(Affordance::WrapGrasp),
            acc.average(),
        ];
        self.push_row(name, values)
    }

    /// The layout of the normals tables: rows of pixels × mean and median angle (2
    /// decimals) and % within 11.25°, 22.5°, 30° (1 decimal).
    pub fn normals_table(title: &str) -> Self {
        Self::new(
            title,
            "pixels",
            &[],
            vec![
                Column::new("mean °", 2),
                Column::new("median °", 2),
                Column::new("< 11.25° %", 1),
                Column::new("< 22.5° %", 1),
                Column::new("< 30° %", 1),
            ],
        )
    }

    /// Appends the mean over `acc`'s images to a [`Table::normals_table`] table.
    pub fn push_normals_row(
        &mut self,
        name: &str,
        acc: &AngularAccumulator,
    ) -> Result<(), EvalError> {
        let values = match acc.mean() {
            Some(m) => m.values().map(Some).to_vec(),
            None => vec![None; 5],
        };
        self.push_row(name, values)
    }

    fn cell(&self, value_index: usize, v: Option<f64>) -> String {
        let c = &self.columns[value_index % self.columns.len().max(1)];
        match v {
            Some(x) => format!("{:.*}", c.decimals, x),
            None => MISSING.to_string(),
        }
    }

    /// Header text of value column `i`: "group column" when grouped.
    fn header(&self, i: usize) -> String {
        let c = &self.columns[i % self.columns.len()].name;
        match self.groups.get(i / self.columns.len()) {
            Some(g) => format!("{g} {c}"),
            None => c.clone(),
        }
    }

    /// GitHub-flavoured Markdown: a bold caption line, then the table; grouped headers are
    /// written "group column"; numbers right-aligned.
    pub fn to_markdown(&self) -> String {
        let mut s = format!("**{}**\n\n", self.title);
        s.push_str(&format!("| {} |", self.row_label));
        for i in 0..self.width() {
            s.push_str(&format!(" {} |", self.header(i)));
        }
        s.push_str("\n|---|");
        for _ in 0..self.width() {
            s.push_str("---:|");
        }
        s.push('\n');
        for r in &self.rows {
            s.push_str(&format!("| {} |", r.name));
            for (i, v) in r.values.iter().enumerate() {
                s.push_str(&format!(" {} |", self.cell(i, *v)));
            }
            s.push('\n');
        }
        s
    }

    /// Aligned plain text for the terminal: caption, a group header line when grouped, the
    /// column header line, a rule, then the rows.
    pub fn to_text(&self) -> String {
        let len = |s: &str| s.chars().count();
        let cells: Vec<Vec<String>> = self
            .rows
            .iter()
            .map(|r| {
                (0..self.width())
                    .map(|i| self.cell(i, r.values[i]))
                    .collect()
            })
            .collect();
        let name_w = self
            .rows
            .iter()
            .map(|r| len(&r.name))
            .chain([len(&self.row_label)])
            .max()
            .unwrap_or(0);
        let mut col_w: Vec<usize> = (0..self.width())
            .map(|i| {
                let head = len(&self.columns[i % self.columns.len()].name);
                cells
                    .iter()
                    .map(|r| len(&r[i]))
                    .chain([head])
                    .max()
                    .unwrap_or(0)
            })
            .collect();
        // Widen the last column of a group whose name is longer than its columns.
        let nc = self.columns.len();
        for (g, name) in self.groups.iter().enumerate() {
            let span: usize = col_w[g * nc..(g + 1) * nc].iter().sum::<usize>() + 2 * (nc - 1);
            if len(name) > span {
                col_w[(g + 1) * nc - 1] += len(name) - span;
            }
        }
        let pad_left = |s: &str, w: usize| format!("{}{s}", " ".repeat(w.saturating_sub(len(s))));
        let pad_right = |s: &str, w: usize| format!("{s}{}", " ".repeat(w.saturating_sub(len(s))));
        let mut out = format!("{}\n", self.title);
        if !self.groups.is_empty() {
            let mut line = pad_right("", name_w);
            for (g, name) in self.groups.iter().enumerate() {
                let span: usize = col_w[g * nc..(g + 1) * nc].iter().sum::<usize>() + 2 * (nc - 1);
                line.push_str(" | ");
                line.push_str(&pad_right(name, span));
            }
            out.push_str(line.trim_end());
            out.push('\n');
        }
        let mut head = pad_right(&self.row_label, name_w);
        for (i, w) in col_w.iter().enumerate() {
            head.push_str(if i % nc == 0 { " | " } else { "  " });
            head.push_str(&pad_left(&self.columns[i % nc].name, *w));
        }
        out.push_str(&head);
        out.push('\n');
        out.push_str(&"-".repeat(len(&head)));
        out.push('\n');
        for (r, row_cells) in self.rows.iter().zip(&cells) {
            let mut line = pad_right(&r.name, name_w);
            for (i, c) in row_cells.iter().enumerate() {
                line.push_str(if i % nc == 0 { " | " } else { "  " });
                line.push_str(&pad_left(c, col_w[i]));
            }
            out.push_str(&line);
            out.push('\n');
        }
        out
    }

    /// Pretty JSON of the whole table (this struct's serde form; missing values `null`).
    pub fn to_json(&self) -> String {
        // A Table holds only strings, integers and floats: serialising cannot fail, and
        // serde_json writes non-finite floats as null.
        serde_json::to_string_pretty(self).unwrap_or_default()
    }
}

impl std::fmt::Display for Table {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.to_text())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::depth::DepthMetrics;

    fn tiny() -> Table {
        let mut t = Table::new(
            "Tiny",
            "method",
            &["all", "contain"],
            vec![Column::new("RMSE", 3), Column::new("δ1.05", 1)],
        );
        t.push_row("raw", vec![Some(0.06061), Some(29.44), None, Some(100.0)])
            .unwrap();
        t.push_row(
            "a4t",
            vec![Some(0.0424), Some(87.65), Some(0.0464), Some(0.0)],
        )
        .unwrap();
        t
    }

    #[test]
    fn test_markdown_of_tiny_table() {
        let want = "**Tiny**\n\n\
            | method | all RMSE | all δ1.05 | contain RMSE | contain δ1.05 |\n\
            |---|---:|---:|---:|---:|\n\
            | raw | 0.061 | 29.4 | — | 100.0 |\n\
            | a4t | 0.042 | 87.7 | 0.046 | 0.0 |\n";
        assert_eq!(tiny().to_markdown(), want);
    }

    #[test]
    fn test_text_layout_is_aligned() {
        let want = "Tiny\n\
            \x20      | all          | contain\n\
            method |  RMSE  δ1.05 |  RMSE  δ1.05\n\
            ------------------------------------\n\
            raw    | 0.061   29.4 |     —  100.0\n\
            a4t    | 0.042   87.7 | 0.046    0.0\n";
        assert_eq!(tiny().to_text(), want, "\n{}", tiny());
    }

    #[test]
    fn test_json_round_trip_and_row_check() {
        let t = tiny();
        let back: Table = serde_json::from_str(&t.to_json()).unwrap();
        assert_eq!(back, t);
        assert!(t.to_json().contains("null"));
        let mut t = t;
        assert!(matches!(
            t.push_row("bad", vec![Some(1.0)]),
            Err(EvalError::RowLength {
                expected: 4,
                actual: 1,
                ..
            })
        ));
    }

    #[test]
    fn test_presets_have_paper_layouts() {
        let mut t2 = Table::depth_table_ii("Table II");
        assert_eq!(t2.width(), 24);
        let mut acc = DepthAccumulator::new();
        acc.add(
            DepthRegion::Contain,
            DepthMetrics {
                rmse_m: 0.046,
                rel: 0.1,
                mae_m: 0.03,
                delta_105_pct: 50.0,
                delta_110_pct: 70.0,
                delta_125_pct: 90.0,
                num_pixels: 10,
                num_missing: 0,
            },
        );
        t2.push_depth_row("a4t", &acc).unwrap();
        let md = t2.to_markdown();
        assert!(
            md.contains(
                "| a4t | — | — | — | — | — | — | 0.0460 | 0.1000 | 0.0300 | 50.0 | 70.0 | 90.0 | —"
            ),
            "{md}"
        );
        assert!(md.contains("| wrap-grasp RMSE |"));
        let t1 = Table::affordance_table_i("Table I");
        assert_eq!(t1.width(), 4);
        assert!(
            t1.to_markdown()
                .contains("| variant | contain | support | wrap-grasp | average |")
        );
    }
}
