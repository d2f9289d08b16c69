//! Markdown tables of figures over seeds.

/// The header of a table whose cells are a figure's mean ± std over seeds, one column per name.
pub fn seed_table_header<S: AsRef<str>>(columns: &[S]) -> String {
    let names: Vec<&str> = columns.iter().map(AsRef::as_ref).collect();
    format!(
        "| % unless a row names its unit (mean ± std [95 % interval of the mean, Student's t] over n seeds) | {} |\n|---|{}|\n",
        names.join(" | "),
        names.iter().map(|_| "---:").collect::<Vec<_>>().join("|")
    )
}
