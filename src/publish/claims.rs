//! The paper's claims, each measured on this repository's ablation runs, with its effect, the
//! effect's 95 % interval over seeds, and a verdict. Read from the ablations' coverage.csv (one
//! row per run) and each run's log.csv, so it is rebuilt whenever either ablation reports.

use serde::Deserialize;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use super::plots::variant_label;
use crate::algo::RunDir;
use crate::eval::EvalError;
use crate::eval::{difference, SeedStats};
use crate::eval::{field_scale, read_log_columns};

/// One run of an ablation's table: its figures by coverage.csv column, and two of its log.
#[derive(Debug, Clone)]
struct Run {
    variant: String,
    figures: BTreeMap<String, f64>,
    /// Mean episode_skill_reward over the last tenth of training.
    final_skill_reward: Option<f64>,
    /// Mean episode_return over all of training: the area under the return curve per iteration.
    mean_return: Option<f64>,
    /// When the return first reached half its rise, in % of training (`half_rise`; 100 when it
    /// never rose).
    half_rise: Option<f64>,
}

/// The fraction of the training iterations at the end over which the final skill reward is averaged.
const FINAL_FRACTION: f64 = 0.1;

fn read_table(ablation_dir: &Path) -> Result<Vec<Run>, EvalError> {
    let path = ablation_dir.join("coverage.csv");
    if !path.exists() {
        return Ok(Vec::new());
    }
    let bad = |message: String| EvalError::Policy {
        path: path.clone(),
        message,
    };
    let mut reader = csv::Reader::from_path(&path).map_err(|e| bad(e.to_string()))?;
    let headers = reader.headers().map_err(|e| bad(e.to_string()))?.clone();
    let mut runs = Vec::new();
    for record in reader.records() {
        let record = record.map_err(|e| bad(e.to_string()))?;
        let get = |name: &str| headers.iter().position(|h| h == name).and_then(|i| record.get(i));
        let Some(variant) = get("variant") else {
            return Err(bad("rows need a `variant` column (rebuild it with --report)".into()));
        };
        // Tables written before the `run` column: the run folder by its name.
        let run = match (get("run"), get("seed")) {
            (Some(run), _) => PathBuf::from(run),
            (None, Some(seed)) => Path::new("runs").join(format!("{variant}-seed{seed}")),
            (None, None) => return Err(bad("rows need a `run` or a `seed` column".into())),
        };
        let figures = headers
            .iter()
            .zip(record.iter())
            .filter_map(|(h, v)| v.parse::<f64>().ok().map(|v| (h.to_string(), v)))
            .collect();
        let log = RunDir::new(&ablation_dir.join(&run)).log();
        let (final_skill_reward, mean_return, half_rise) = log_figures(&log)?;
        runs.push(Run {
            variant: variant.to_string(),
            figures,
            final_skill_reward,
            mean_return,
            half_rise,
        });
    }
    Ok(runs)
}

/// A run's final skill reward, mean return and half-rise point, from its log.
fn log_figures(log: &Path) -> Result<(Option<f64>, Option<f64>, Option<f64>), EvalError> {
    if !log.exists() {
        return Ok((None, None, None));
    }
    let rows = read_log_columns(log, &["episode_skill_reward", "episode_return"])?;
    let mean = |values: Vec<f64>| (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64);
    let tail = share_of(rows.len(), FINAL_FRACTION);
    let skill = mean(
        rows[rows.len().saturating_sub(tail)..]
            .iter()
            .filter_map(|r| r[0])
            .collect(),
    );
    let returns: Vec<f64> = rows.iter().filter_map(|r| r[1]).collect();
    let ret = mean(returns.clone());
    Ok((skill, ret, half_rise(&returns)))
}

/// How fast a return curve rises, apart from how high: the point of training, in %, where its
/// moving mean over a twentieth of training first reaches half of its rise, from its mean over
/// the first tenth to its mean over the last. A curve that does not rise never gets there: 100 %.
/// None for a log too short to tell.
fn half_rise(returns: &[f64]) -> Option<f64> {
    let returns: Vec<f64> = returns.iter().copied().filter(|r| r.is_finite()).collect();
    let n = returns.len();
    let mean = |xs: &[f64]| xs.iter().sum::<f64>() / xs.len() as f64;
    let tenth = share_of(n, FINAL_FRACTION);
    if n < 2 * tenth {
        return None;
    }
    let (start, end) = (mean(&returns[..tenth]), mean(&returns[n - tenth..]));
    let window = share_of(n, 0.05);
    let halfway = start + 0.5 * (end - start);
    let reached = (window..=n).find(|&i| mean(&returns[i - window..i]) >= halfway);
    Some(match reached {
        Some(i) if end > start => 100.0 * i as f64 / n as f64,
        _ => 100.0,
    })
}

/// How many of `n` iterations make up `fraction` of them (at least one).
fn share_of(n: usize, fraction: f64) -> usize {
    ((n as f64 * fraction).ceil() as usize).max(1)
}

/// What a claim says of its effect.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Direction {
    /// The claim holds when the effect is above zero.
    Positive,
    /// … below zero.
    Negative,
    /// … not below minus this margin (non-inferiority): it holds when the whole interval lies
    /// above −margin, fails when it lies below it.
    NotBelow(f64),
}

/// A difference of seed means a − b, with Welch's 95 % interval (none for a single seed).
type Effect = (f64, Option<(f64, f64)>);

/// Where a difference's interval lies, for a claim of `Direction`.
#[derive(PartialEq)]
enum Side {
    Holds,
    Opposite,
    /// Zero with zero spread: both variants equal in every seed.
    Equal,
    Open,
}

impl Direction {
    fn side(self, (lo, hi): (f64, f64)) -> Side {
        let (holds, opposite) = match self {
            Direction::Positive => (lo > 0.0, hi < 0.0),
            Direction::Negative => (hi < 0.0, lo > 0.0),
            Direction::NotBelow(margin) => (lo > -margin, hi < -margin),
        };
        if lo == 0.0 && hi == 0.0 && !matches!(self, Direction::NotBelow(_)) {
            Side::Equal
        } else if holds {
            Side::Holds
        } else if opposite {
            Side::Opposite
        } else {
            Side::Open
        }
    }
}

struct Claim {
    claim: String,
    paper: String,
    /// The effect shown: against the other variant with the highest (or lowest) seed mean, in
    /// the units of `unit`.
    effect: Option<Effect>,
    /// Against every other variant with runs, by label: a claim over "every other" needs each.
    against_each: Vec<(String, Effect)>,
    unit: String,
    direction: Direction,
}

impl Claim {
    fn verdict(&self) -> String {
        if self.effect.is_none() {
            return "not measured: no run has this figure".into();
        }
        let mut sides = Vec::new();
        for (other, (_, interval)) in &self.against_each {
            let Some(interval) = *interval else {
                return "inconclusive: one seed, no interval".into();
            };
            sides.push((other, self.direction.side(interval)));
        }
        let first = |wanted: Side| sides.iter().find(|(_, side)| *side == wanted).map(|(other, _)| other);
        if let Some(other) = first(Side::Opposite) {
            format!("not reproduced: the opposite holds against {other}")
        } else if let Some(other) = first(Side::Equal) {
            format!("not reproduced: equal to {other} in every seed")
        } else if sides.iter().all(|(_, side)| *side == Side::Holds) {
            "reproduced".into()
        } else {
            "inconclusive at this budget".into()
        }
    }

    fn row(&self) -> String {
        let amount = |d: f64| match self.unit.as_str() {
            "" => format!("{d:+.2}"),
            unit => format!("{d:+.2} {unit}"),
        };
        let effect = match self.effect {
            None => "–".to_string(),
            Some((d, None)) => amount(d),
            Some((d, Some((lo, hi)))) => format!("{} [{lo:+.2}, {hi:+.2}]", amount(d)),
        };
        format!("| {} | {} | {effect} | {} |", self.claim, self.paper, self.verdict())
    }
}

fn values<'a>(runs: &'a [Run], variant: &'a str, pick: impl Fn(&Run) -> Option<f64> + 'a) -> Vec<f64> {
    runs.iter().filter(|r| r.variant == variant).filter_map(pick).collect()
}

/// Of `candidates`, the one whose seed mean of `pick` is highest (`highest`) or lowest, with its values.
fn extreme<'a>(
    runs: &[Run],
    candidates: &[&'a str],
    pick: &dyn Fn(&Run) -> Option<f64>,
    highest: bool,
) -> Option<(&'a str, Vec<f64>)> {
    candidates
        .iter()
        .map(|&v| (v, values(runs, v, pick)))
        .filter(|(_, x)| !x.is_empty())
        .max_by(|a, b| {
            let (ma, mb) = (SeedStats::of(&a.1).mean, SeedStats::of(&b.1).mean);
            if highest {
                ma.total_cmp(&mb)
            } else {
                mb.total_cmp(&ma)
            }
        })
}

/// A claim as a comparison: `variant` against the other variant with the highest (or lowest)
/// seed mean of `measure`.
struct Comparison<'a> {
    claim: &'a str,
    paper: &'a str,
    variant: &'a str,
    others: &'a [&'a str],
    measure: &'a dyn Fn(&Run) -> Option<f64>,
    against_highest: bool,
    unit: &'a str,
    direction: Direction,
}

impl Comparison<'_> {
    fn on(&self, runs: &[Run]) -> Claim {
        let mine = values(runs, self.variant, self.measure);
        let against_each = if mine.is_empty() {
            Vec::new()
        } else {
            self.others
                .iter()
                .map(|&other| (other, values(runs, other, self.measure)))
                .filter(|(_, theirs)| !theirs.is_empty())
                .map(|(other, theirs)| (variant_label(other), difference(&mine, &theirs)))
                .collect()
        };
        let (claim, effect) = match extreme(runs, self.others, self.measure, self.against_highest) {
            Some((other, theirs)) if !mine.is_empty() => (
                format!(
                    "{} ({} − {}, n = {} and {})",
                    self.claim,
                    variant_label(self.variant),
                    variant_label(other),
                    mine.len(),
                    theirs.len()
                ),
                Some(difference(&mine, &theirs)),
            ),
            _ => (self.claim.to_string(), None),
        };
        Claim {
            claim,
            paper: self.paper.to_string(),
            effect,
            against_each,
            unit: self.unit.to_string(),
            direction: self.direction,
        }
    }
}

/// "`variant`'s `measure` is below `bound`": its seed mean against a fixed value, with the
/// Student's t interval of that mean.
struct Bound<'a> {
    claim: &'a str,
    paper: &'a str,
    variant: &'a str,
    measure: &'a dyn Fn(&Run) -> Option<f64>,
    bound: f64,
    unit: &'a str,
}

impl Bound<'_> {
    fn on(&self, runs: &[Run]) -> Claim {
        let mine = values(runs, self.variant, self.measure);
        let bound = format!("{}{}", self.bound, if self.unit == "pp" { " %" } else { "" });
        let (claim, effect) = if mine.is_empty() {
            (self.claim.to_string(), None)
        } else {
            let stats = SeedStats::of(&mine);
            let shift = |v: f64| v - self.bound;
            let interval = stats.ci95.map(|h| (shift(stats.mean - h), shift(stats.mean + h)));
            let claim = format!(
                "{} ({} − {bound}, n = {})",
                self.claim,
                variant_label(self.variant),
                mine.len()
            );
            (claim, Some((shift(stats.mean), interval)))
        };
        Claim {
            claim,
            paper: self.paper.to_string(),
            effect,
            against_each: effect.map(|e| (bound, e)).into_iter().collect(),
            unit: self.unit.to_string(),
            direction: Direction::Negative,
        }
    }
}

fn figure(name: &str) -> impl Fn(&Run) -> Option<f64> + '_ {
    move |r: &Run| r.figures.get(name).map(|v| field_scale(name) * v)
}

/// The paper's claims, as data (`paper_claims.toml`).
const PAPER_CLAIMS: &str = include_str!("paper_claims.toml");

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct PaperClaims {
    claims: Vec<ClaimSpec>,
}

/// One claim of `paper_claims.toml`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ClaimSpec {
    /// The ablation whose runs test it: `discriminator` or `policy`.
    table: String,
    claim: String,
    paper: String,
    variant: String,
    test: Test,
    #[serde(default)]
    against: Vec<String>,
    bound: Option<f64>,
    /// With `test = "not_below"`: how far below the others the variant may be (in `unit`).
    #[serde(default)]
    margin: f64,
    measure: String,
    unit: String,
}

#[derive(Debug, Clone, Copy, Deserialize)]
#[serde(rename_all = "snake_case")]
enum Test {
    Above,
    Below,
    Under,
    NotBelow,
}

/// A run's value of the measure `name`: a figure of its logs, or a coverage.csv column in %.
fn measure(name: &str) -> Box<dyn Fn(&Run) -> Option<f64> + '_> {
    match name {
        "final_skill_reward" => Box::new(|r: &Run| r.final_skill_reward),
        "mean_return" => Box::new(|r: &Run| r.mean_return),
        "half_rise" => Box::new(|r: &Run| r.half_rise),
        column => Box::new(figure(column)),
    }
}

impl ClaimSpec {
    fn on(&self, runs: &[Run]) -> Claim {
        let measure = measure(&self.measure);
        let against: Vec<&str> = self.against.iter().map(String::as_str).collect();
        let comparison = |against_highest, direction| Comparison {
            claim: &self.claim,
            paper: &self.paper,
            variant: &self.variant,
            others: &against,
            measure: measure.as_ref(),
            against_highest,
            unit: &self.unit,
            direction,
        };
        match self.test {
            Test::Above => comparison(true, Direction::Positive).on(runs),
            Test::Below => comparison(false, Direction::Negative).on(runs),
            Test::NotBelow => comparison(true, Direction::NotBelow(self.margin)).on(runs),
            Test::Under => Bound {
                claim: &self.claim,
                paper: &self.paper,
                variant: &self.variant,
                measure: measure.as_ref(),
                bound: self.bound.unwrap_or(0.0),
                unit: &self.unit,
            }
            .on(runs),
        }
    }
}

fn paper_claims() -> Vec<ClaimSpec> {
    toml::from_str::<PaperClaims>(PAPER_CLAIMS)
        .expect("paper_claims.toml is valid (tested)")
        .claims
}

/// results/claims.md: every claim the two ablations test, from whatever runs they have.
pub fn claims_markdown(results: &Path, command_note: &str) -> Result<String, EvalError> {
    let tables = [
        ("discriminator", read_table(&results.join("discriminator"))?),
        ("policy", read_table(&results.join("policy"))?),
        ("objective", read_table(&results.join("objective"))?),
    ];
    let claims: Vec<Claim> = paper_claims()
        .iter()
        .map(|spec| {
            let runs = tables
                .iter()
                .find(|(name, _)| *name == spec.table)
                .map_or(&[][..], |(_, r)| r);
            spec.on(runs)
        })
        .collect();
    let mut md = String::from("# The paper's claims, measured\n\n");
    md.push_str(command_note);
    md.push_str(
        "- effect: the seed mean of the first variant named minus that of the second (pp: percentage points; the \
         second is the best, or for \"lowest\" the worst, other variant by its seed mean); in brackets Welch's 95 % \
         interval of that difference over seeds (unequal variances, Student's t)\n\
         - verdict, from the same interval against each other variant, not only the one shown: reproduced when every \
         interval lies on the claim's side of zero, not reproduced when one lies on the other side (or the two \
         variants are equal in every seed), inconclusive otherwise or with one seed. Each row is its own 95 % test, \
         uncorrected for the others: among this many rows, one resolved by chance is to be expected\n\
         - a claim that a variant is not below others (non-inferiority): it holds when the interval lies above \
         minus its margin, fails when the interval lies below it\n\
         - a claim against a fixed value (\"under half\"): the variant's seed mean minus that value, with the \
         Student's t interval of the mean\n\
         - skill reward: the mean episode sum of ω^S r^S over the last tenth of training; coverage as in \
         discriminator/coverage.md and policy/coverage.md\n\n",
    );
    md.push_str("| claim | paper | measured effect [95 % interval] | verdict |\n|---|---|---:|---|\n");
    for claim in &claims {
        let _ = writeln!(md, "{}", claim.row());
    }
    Ok(md)
}

/// Where the claims table goes.
pub fn claims_path(results: &Path) -> PathBuf {
    results.join("claims.md")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_paper_claim_names_a_table_a_test_and_what_it_needs() {
        let claims = paper_claims();
        assert_eq!(claims.len(), 21);
        for c in &claims {
            assert!(
                ["discriminator", "policy", "objective"].contains(&c.table.as_str()),
                "{}",
                c.claim
            );
            match c.test {
                Test::Under => assert!(c.bound.is_some() && c.against.is_empty(), "{}", c.claim),
                Test::Above | Test::Below => assert!(!c.against.is_empty() && c.bound.is_none(), "{}", c.claim),
                Test::NotBelow => assert!(!c.against.is_empty() && c.margin > 0.0, "{}", c.claim),
            }
        }
    }

    #[test]
    fn the_committed_claims_table_is_rebuilt_line_for_line_from_the_committed_runs() {
        let results = Path::new(env!("CARGO_MANIFEST_DIR")).join("results");
        let committed = std::fs::read_to_string(claims_path(&results)).unwrap();
        let rebuilt = claims_markdown(&results, "").unwrap();
        let table = |md: &str| {
            md.lines()
                .filter(|l| l.starts_with('|'))
                .map(String::from)
                .collect::<Vec<_>>()
        };
        assert_eq!(table(&rebuilt), table(&committed));
        assert_eq!(
            table(&committed).len(),
            2 + 21,
            "twelve claims of the paper, nine of the objectives study"
        );
    }

    fn run(variant: &str, coverage: f64) -> Run {
        Run {
            variant: variant.into(),
            figures: [("coverage".to_string(), coverage)].into_iter().collect(),
            final_skill_reward: None,
            mean_return: None,
            half_rise: None,
        }
    }

    /// MD well above SD1 in three seeds, and SD2's three seeds at `sd2`.
    fn md_sd1_and_sd2(sd2: [f64; 3]) -> Vec<Run> {
        let fixed = [
            ("md", 0.60),
            ("md", 0.62),
            ("md", 0.61),
            ("sd1", 0.40),
            ("sd1", 0.42),
            ("sd1", 0.41),
        ];
        let fixed = fixed.iter().map(|&(v, c)| run(v, c));
        fixed.chain(sd2.iter().map(|&c| run("sd2", c))).collect()
    }

    #[test]
    fn a_clear_difference_is_reproduced_and_an_overlap_is_inconclusive() {
        let runs = md_sd1_and_sd2([0.35, 0.45, 0.40]);
        let coverage = figure("coverage");
        let test = |variant: &'static str, others: &'static [&'static str], direction| Comparison {
            claim: "a claim",
            paper: "–",
            variant,
            others,
            measure: &coverage,
            against_highest: true,
            unit: "pp",
            direction,
        };
        let positive = test("md", &["sd1", "sd2"], Direction::Positive).on(&runs);
        assert!(positive.claim.contains("MD − SD1"), "{}", positive.claim);
        let (d, ci) = positive.effect.unwrap();
        assert!((d - 20.0).abs() < 1e-9 && ci.unwrap().0 > 0.0);
        assert_eq!(positive.verdict(), "reproduced");
        let negative = test("md", &["sd1", "sd2"], Direction::Negative).on(&runs);
        assert_eq!(negative.verdict(), "not reproduced: the opposite holds against SD1");
        let close = test("sd2", &["sd1"], Direction::Positive).on(&runs);
        assert_eq!(close.verdict(), "inconclusive at this budget");
        let one: Vec<Run> = vec![run("md", 0.6), run("sd1", 0.4)];
        let single = test("md", &["sd1"], Direction::Positive).on(&one);
        assert_eq!(single.verdict(), "inconclusive: one seed, no interval");
        let still: Vec<Run> = ["md", "md", "sd3", "sd3"].iter().map(|&v| run(v, 0.0)).collect();
        let equal = test("sd3", &["md"], Direction::Negative).on(&still);
        assert_eq!(equal.verdict(), "not reproduced: equal to MD in every seed");
        // Above the best by mean (SD1) but not resolved against a noisy one (SD2): not reproduced
        // until every comparison is.
        let noisy = md_sd1_and_sd2([0.05, 0.75, 0.40]);
        let over_both = test("md", &["sd1", "sd2"], Direction::Positive).on(&noisy);
        assert!(over_both.claim.contains("MD − SD1"), "{}", over_both.claim);
        assert!(over_both.effect.unwrap().1.unwrap().0 > 0.0, "resolved against SD1");
        assert_eq!(over_both.verdict(), "inconclusive at this budget");
        let none = test("omoe", &["sd1"], Direction::Positive).on(&one);
        assert_eq!(none.verdict(), "not measured: no run has this figure");
    }

    #[test]
    fn the_half_rise_point_measures_speed_not_height() {
        let step =
            |at: usize, height: f64| -> Vec<f64> { (0..100).map(|i| if i < at { 0.0 } else { height }).collect() };
        let at = |r: &[f64]| half_rise(r).unwrap();
        let ramp: Vec<f64> = (0..100).map(|i| i as f64).collect();
        // The ramp's moving mean (5 wide) first reaches the middle of 4.5 … 94.5 with iteration 53.
        assert!((at(&ramp) - 53.0).abs() < 1e-9, "{}", at(&ramp));
        // A step: once three of the window's five iterations are past it.
        assert!((at(&step(20, 1.0)) - 23.0).abs() < 1e-9, "{}", at(&step(20, 1.0)));
        assert_eq!(at(&step(20, 1.0)), at(&step(20, 50.0)), "the same rise at any height");
        assert!(
            at(&step(20, 1.0)) < at(&step(60, 50.0)),
            "a low early rise is the earlier"
        );
        assert_eq!(half_rise(&[3.0; 100]), Some(100.0), "flat: never rises");
        let falling: Vec<f64> = ramp.iter().rev().copied().collect();
        assert_eq!(half_rise(&falling), Some(100.0), "falling: never rises");
        let mut gappy = step(20, 1.0);
        gappy.insert(50, f64::NAN);
        assert_eq!(
            half_rise(&gappy),
            half_rise(&step(20, 1.0)),
            "a NaN iteration is left out"
        );
        assert_eq!(half_rise(&[1.0]), None, "too short");
    }

    #[test]
    fn not_below_holds_within_its_margin_and_fails_beyond_it() {
        let claim = |mine: [f64; 3]| {
            ClaimSpec {
                table: "objective".into(),
                claim: "new's coverage is not below MD's".into(),
                paper: "–".into(),
                variant: "sd2".into(),
                test: Test::NotBelow,
                against: vec!["md".into()],
                bound: None,
                margin: 5.0,
                measure: "coverage".into(),
                unit: "pp".into(),
            }
            .on(&md_sd1_and_sd2(mine))
            .verdict()
        };
        // MD's coverage is 0.60, 0.62, 0.61 in md_sd1_and_sd2.
        assert_eq!(
            claim([0.59, 0.60, 0.61]),
            "reproduced",
            "1 pp below, tightly: within 5 pp"
        );
        assert!(claim([0.40, 0.41, 0.42]).starts_with("not reproduced"), "20 pp below");
        assert_eq!(claim([0.30, 0.60, 0.90]), "inconclusive at this budget");
    }

    #[test]
    fn a_claim_against_a_fixed_value() {
        let share = figure("coverage");
        let under_half = |runs: &[Run]| {
            Bound {
                claim: "under half",
                paper: "–",
                variant: "sd3",
                measure: &share,
                bound: 50.0,
                unit: "pp",
            }
            .on(runs)
        };
        let still: Vec<Run> = (0..3).map(|_| run("sd3", 0.0)).collect();
        let c = under_half(&still);
        assert!(c.claim.contains("SD3 − 50 %, n = 3"), "{}", c.claim);
        assert_eq!(c.effect, Some((-50.0, Some((-50.0, -50.0)))));
        assert_eq!(c.verdict(), "reproduced");
        let busy: Vec<Run> = [0.6, 0.7, 0.65].iter().map(|&v| run("sd3", v)).collect();
        assert_eq!(
            under_half(&busy).verdict(),
            "not reproduced: the opposite holds against 50 %"
        );
        assert_eq!(under_half(&still[..1]).verdict(), "inconclusive: one seed, no interval");
        assert_eq!(under_half(&[]).verdict(), "not measured: no run has this figure");
    }
}
