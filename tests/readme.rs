//! The README and results/README.md quote the committed results as they are: each table they
//! copy from results/ is that file's table, line for line, so a rerun that changes results/
//! cannot leave them telling the old numbers.

use std::path::Path;

/// Tables each document copies, by the results file they come from.
const QUOTED: [(&str, &str); 6] = [
    ("README.md", "results/claims.md"),
    ("results/README.md", "results/discriminator/coverage.md"),
    ("results/README.md", "results/policy/coverage.md"),
    ("results/README.md", "results/go2/discriminator/coverage.md"),
    ("results/README.md", "results/objective/coverage.md"),
    ("results/README.md", "results/downstream/goal/summary.md"),
];

fn read(path: &str) -> String {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))
}

/// Every markdown table of a document: runs of consecutive lines that start with `|`.
fn tables(markdown: &str) -> Vec<Vec<&str>> {
    let mut tables = Vec::new();
    let mut current = Vec::new();
    for line in markdown.lines() {
        if line.starts_with('|') {
            current.push(line);
        } else if !current.is_empty() {
            tables.push(std::mem::take(&mut current));
        }
    }
    if !current.is_empty() {
        tables.push(current);
    }
    tables
}

#[test]
fn readme_quotes_the_committed_tables_unchanged() {
    for (document, source) in QUOTED {
        let text = read(document);
        let readme_tables = tables(&text);
        let quoted = read(source);
        let table = tables(&quoted)
            .into_iter()
            .next()
            .unwrap_or_else(|| panic!("{source} has no table"));
        assert!(
            readme_tables.contains(&table),
            "{document} does not quote {source}'s table as it is now: copy it again after `--report` \
             (its first row: {})",
            table[0]
        );
    }
}

#[test]
fn tables_are_found_line_for_line() {
    let doc = "text\n| a | b |\n|---|---|\n| 1 | 2 |\nmore\n| c |\n";
    assert_eq!(
        tables(doc),
        vec![vec!["| a | b |", "|---|---|", "| 1 | 2 |"], vec!["| c |"]]
    );
}
