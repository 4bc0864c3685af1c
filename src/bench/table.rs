//! `skillgraph bench table`: the one table of measured figures in `docs/performance.md`, written
//! from the benches' recorded output so it cannot drift from what they printed.
//!
//! - A **record** (`docs/performance/records/NAME.txt`) is a bench's output as
//!   `scripts/record-bench.sh` saved it: `# command: …`, `# date: …`, `# machine: …` header lines,
//!   then the bench's `name value unit` lines (`name value` too; other lines are ignored).
//! - The **rows** (`docs/performance/rows.tsv`) say what the table shows, one row per figure:
//!   `section`, `figure`, `value`, `peer`, `source`, tab-separated. A value holds placeholders
//!   `{line}` (the recorded value and its unit) or `{line:n}` (the value alone), filled from the
//!   record named in `source`; the command, date and machine columns come from that record's
//!   header, and the date links to the record. A row whose source is
//!   `earlier: DATE, MACHINE, COMMAND` keeps its value as written: a figure measured before
//!   records were kept, or by hand (`time`, a service run).
//!
//! The table goes between the `<!-- bench-table -->` and `<!-- /bench-table -->` lines of
//! `docs/performance.md`. A row with a sixth cell, `headline`, is also one line of the README's
//! figures (between `<!-- bench-headlines -->` and `<!-- /bench-headlines -->`): the headline, the
//! value and the peer. `--check` fails when what is there differs from what the records give.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{anyhow, bail, Context};

/// Where the table starts and ends in `docs/performance.md`.
pub const TABLE: (&str, &str) = ("<!-- bench-table -->", "<!-- /bench-table -->");
/// Where the headline figures start and end in the README.
pub const HEADLINES: (&str, &str) = ("<!-- bench-headlines -->", "<!-- /bench-headlines -->");

#[derive(Debug, clap::Args)]
pub struct TableArgs {
    /// The folder holding `rows.tsv` and `records/`.
    #[arg(long, default_value = "docs/performance")]
    pub dir: PathBuf,
    /// The document whose table is written (between its bench-table markers).
    #[arg(long, default_value = "docs/performance.md")]
    pub doc: PathBuf,
    /// The document whose headline figures are written (between its bench-headlines markers).
    #[arg(long, default_value = "README.md")]
    pub readme: PathBuf,
    /// Compare instead of writing: fail when the document's table is not what the records give.
    #[arg(long)]
    pub check: bool,
}

/// One bench's recorded output.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Record {
    pub command: String,
    pub date: String,
    pub machine: String,
    /// Line name → (value, unit).
    pub lines: BTreeMap<String, (f64, String)>,
}

impl Record {
    pub fn parse(text: &str) -> Self {
        let mut record = Record::default();
        for line in text.lines() {
            if let Some(header) = line.strip_prefix("# ") {
                if let Some((key, value)) = header.split_once(": ") {
                    let value = value.trim().to_string();
                    match key {
                        "command" => record.command = value,
                        "date" => record.date = value,
                        "machine" => record.machine = value,
                        _ => {}
                    }
                }
                continue;
            }
            let parts: Vec<&str> = line.split_whitespace().collect();
            let (name, value, unit) = match parts[..] {
                [name, value, unit] => (name, value, unit),
                [name, value] => (name, value, ""),
                _ => continue,
            };
            if let Ok(v) = value.parse::<f64>() {
                record.lines.insert(name.to_string(), (v, unit.to_string()));
            }
        }
        record
    }
}

/// A figure as the table prints it: three significant digits, thousands grouped with a space.
pub fn number(v: f64) -> String {
    if !v.is_finite() {
        return v.to_string();
    }
    if v.abs() >= 1000.0 {
        let digits = format!("{:.0}", v.abs());
        let mut grouped = String::new();
        for (i, c) in digits.chars().enumerate() {
            if i > 0 && (digits.len() - i) % 3 == 0 {
                grouped.push(' ');
            }
            grouped.push(c);
        }
        return if v < 0.0 {
            format!("-{grouped}")
        } else {
            grouped
        };
    }
    if v.fract() == 0.0 {
        return format!("{v:.0}");
    }
    let decimals = (2 - v.abs().log10().floor() as i32).max(0) as usize;
    format!("{v:.decimals$}")
}

/// Fills `{line}` / `{line:n}` placeholders of `template` from `record`.
pub fn fill(template: &str, record: &Record, source: &str) -> anyhow::Result<String> {
    let mut out = String::new();
    let mut rest = template;
    while let Some(open) = rest.find('{') {
        out.push_str(&rest[..open]);
        let close = rest[open..]
            .find('}')
            .ok_or_else(|| anyhow!("`{template}`: a `{{` without its `}}`"))?;
        let inner = &rest[open + 1..open + close];
        let (name, bare) = match inner.strip_suffix(":n") {
            Some(name) => (name, true),
            None => (inner, false),
        };
        let (value, unit) = record
            .lines
            .get(name)
            .ok_or_else(|| anyhow!("record `{source}` has no line `{name}`"))?;
        out.push_str(&number(*value));
        if !bare && !unit.is_empty() {
            out.push(' ');
            out.push_str(unit);
        }
        rest = &rest[open + close + 1..];
    }
    out.push_str(rest);
    Ok(out)
}

/// What the rows and records give: the markdown table, and the headline list.
#[derive(Debug, Clone, PartialEq)]
pub struct Rendered {
    pub table: String,
    pub headlines: String,
}

/// The markdown table and headline list the rows and records give.
pub fn render(rows: &str, records: &BTreeMap<String, Record>) -> anyhow::Result<Rendered> {
    let mut out = String::from(
        "| figure | value | peer / reference | command | recorded, machine |\n|---|---|---|---|---|\n",
    );
    let mut headlines = String::new();
    let mut section = String::new();
    for (i, line) in rows.lines().enumerate().skip(1) {
        if line.trim().is_empty() {
            continue;
        }
        let cells: Vec<&str> = line.split('\t').collect();
        let (sec, figure, value, peer, source, headline) = match cells[..] {
            [a, b, c, d, e] => (a, b, c, d, e, ""),
            [a, b, c, d, e, f] => (a, b, c, d, e, f),
            _ => bail!(
                "rows.tsv line {}: {} cells, expected 5 or 6",
                i + 1,
                cells.len()
            ),
        };
        if sec != section {
            writeln!(out, "| **{sec}** | | | | |")?;
            section = sec.to_string();
        }
        let (value, command, when) = match source.strip_prefix("earlier: ") {
            Some(earlier) => {
                let mut parts = earlier.splitn(3, ", ");
                let (date, machine, command) = (
                    parts.next().unwrap_or(""),
                    parts.next().unwrap_or(""),
                    parts.next().unwrap_or(""),
                );
                let when = [date, machine]
                    .into_iter()
                    .filter(|s| !s.is_empty())
                    .collect::<Vec<_>>()
                    .join(", ");
                (value.to_string(), command.to_string(), when)
            }
            None => {
                let record = records
                    .get(source)
                    .ok_or_else(|| anyhow!("rows.tsv line {}: no record `{source}`", i + 1))?;
                let value = fill(value, record, source)
                    .with_context(|| format!("rows.tsv line {}", i + 1))?;
                let when = format!(
                    "[{}](performance/records/{source}.txt), {}",
                    record.date, record.machine
                );
                (value, format!("`{}`", record.command), when)
            }
        };
        let shown_peer = if peer.is_empty() { "–" } else { peer };
        writeln!(
            out,
            "| {figure} | {value} | {shown_peer} | {command} | {when} |"
        )?;
        if !headline.is_empty() {
            let against = if peer.is_empty() {
                String::new()
            } else {
                format!("; {peer}")
            };
            writeln!(headlines, "- {headline}: {value}{against}.")?;
        }
    }
    Ok(Rendered {
        table: out,
        headlines,
    })
}

/// Every record of `dir/records/`, by file stem.
pub fn load_records(dir: &Path) -> anyhow::Result<BTreeMap<String, Record>> {
    let mut records = BTreeMap::new();
    let folder = dir.join("records");
    for entry in
        std::fs::read_dir(&folder).with_context(|| format!("reading {}", folder.display()))?
    {
        let path = entry?.path();
        if path.extension().is_some_and(|e| e == "txt") {
            let stem = path
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .to_string();
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            records.insert(stem, Record::parse(&text));
        }
    }
    Ok(records)
}

/// `doc` with the text between the `markers` lines replaced by `text`.
pub fn splice(doc: &str, (begin, end): (&str, &str), text: &str) -> anyhow::Result<String> {
    let (Some(from), Some(to)) = (doc.find(begin), doc.find(end)) else {
        bail!("the document has no `{begin}` … `{end}` lines");
    };
    if to < from {
        bail!("`{end}` comes before `{begin}`");
    }
    Ok(format!("{}{begin}\n{text}{}", &doc[..from], &doc[to..]))
}

/// One document as it is and as the records make it.
#[derive(Debug)]
pub struct Regenerated {
    pub path: PathBuf,
    pub current: String,
    pub fresh: String,
}

/// The performance document and the README as the records make them.
pub fn regenerate(dir: &Path, doc: &Path, readme: &Path) -> anyhow::Result<[Regenerated; 2]> {
    let rows_path = dir.join("rows.tsv");
    let rows = std::fs::read_to_string(&rows_path)
        .with_context(|| format!("reading {}", rows_path.display()))?;
    let rendered = render(&rows, &load_records(dir)?)?;
    let one = |path: &Path, markers, text: &str| -> anyhow::Result<Regenerated> {
        let current =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let fresh =
            splice(&current, markers, text).with_context(|| format!("in {}", path.display()))?;
        Ok(Regenerated {
            path: path.to_path_buf(),
            current,
            fresh,
        })
    };
    Ok([
        one(doc, TABLE, &rendered.table)?,
        one(readme, HEADLINES, &rendered.headlines)?,
    ])
}

pub fn run(args: TableArgs) -> anyhow::Result<()> {
    for doc in regenerate(&args.dir, &args.doc, &args.readme)? {
        let path = doc.path.display();
        if doc.current == doc.fresh {
            println!("{path} matches its records");
        } else if args.check {
            bail!("{path} is not what the records give: run `skillgraph bench table`");
        } else {
            std::fs::write(&doc.path, doc.fresh).with_context(|| format!("writing {path}"))?;
            println!("wrote {path}");
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const RECORD: &str =
        "# command: skillgraph bench sim\n# date: 2026-12-24\n# machine: 2 cores\n\
        warming up\nsim_flocking50_steps_per_s 52811.4 steps/s\nratio 0.9434 ratio\nbare 0.5\n";

    #[test]
    fn a_record_keeps_its_header_and_figure_lines() {
        let r = Record::parse(RECORD);
        assert_eq!(r.command, "skillgraph bench sim");
        assert_eq!(r.date, "2026-12-24");
        assert_eq!(r.lines.len(), 3);
        assert_eq!(r.lines["bare"], (0.5, String::new()));
        assert_eq!(r.lines["ratio"], (0.9434, "ratio".to_string()));
    }

    #[test]
    fn numbers_have_three_significant_digits() {
        assert_eq!(number(52811.4), "52 811");
        assert_eq!(number(1234567.0), "1 234 567");
        assert_eq!(number(0.9434), "0.943");
        assert_eq!(number(17.43), "17.4");
        assert_eq!(number(24.0), "24");
        assert_eq!(number(0.0), "0");
        assert_eq!(number(0.000123), "0.000123");
    }

    #[test]
    fn rows_take_values_from_records_and_keep_earlier_rows() {
        let records = BTreeMap::from([("sim".to_string(), Record::parse(RECORD))]);
        let rows = "section\tfigure\tvalue\tpeer\tsource\n\
            Simulator\tflocking\t{sim_flocking50_steps_per_s}, {ratio:n}×\tref 1 600\tsim\n\
            Service\tsoak\t0 5xx\t\tearlier: 2026-12-15, dev, `bench soak`\n";
        let table = render(rows, &records).unwrap().table;
        assert!(table.contains(
            "| flocking | 52 811 steps/s, 0.943× | ref 1 600 | `skillgraph bench sim` | [2026-12-24](performance/records/sim.txt), 2 cores |"
        ));
        assert!(table.contains("| soak | 0 5xx | – | `bench soak` | 2026-12-15, dev |"));
        assert!(table.contains("| **Service** | | | | |"));
        let missing = "h\th\th\th\th\nS\tf\t{nope}\t\tsim\n";
        assert!(render(missing, &records)
            .unwrap_err()
            .to_string()
            .contains("line 2"));
    }

    #[test]
    fn the_table_goes_between_the_markers() {
        let (begin, end) = TABLE;
        let doc = format!("intro\n{begin}\nold\n{end}\nafter\n");
        assert_eq!(
            splice(&doc, TABLE, "new\n").unwrap(),
            format!("intro\n{begin}\nnew\n{end}\nafter\n")
        );
        assert!(splice("no markers", TABLE, "x").is_err());
    }

    #[test]
    fn a_headline_row_is_also_a_readme_line() {
        let records = BTreeMap::from([("sim".to_string(), Record::parse(RECORD))]);
        let rows = "h\th\th\th\th\th\n\
            Simulator\tflocking\t{sim_flocking50_steps_per_s}\tref 1 600\tsim\tSimulator, flocking\n\
            Simulator\tother\t1 s\t\tearlier: 2026-12-15, dev, `x`\n";
        let rendered = render(rows, &records).unwrap();
        assert_eq!(
            rendered.headlines,
            "- Simulator, flocking: 52 811 steps/s; ref 1 600.\n"
        );
    }
}
