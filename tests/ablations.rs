//! Both ablations run end to end on the smoke config and write every output, parseable and
//! holding the right rows; rerunning skips finished runs; one cell can be run alone.

use modskill::config::Config;
use modskill::experiments::{report, train_cells, Ablation, AblationPlan};
use modskill::publish::variant_label;
use modskill::scratch::ScratchDir;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::atomic::AtomicBool;

fn smoke() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")
}

fn temp_results(name: &str) -> ScratchDir {
    ScratchDir::new(name).unwrap()
}

fn csv_rows(path: &Path) -> Vec<csv::StringRecord> {
    let mut reader = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    reader.records().map(|r| r.unwrap()).collect()
}

fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.len() > 1000 && bytes.starts_with(b"\x89PNG"),
        "{} is not a PNG",
        path.display()
    );
}

/// `untrained`: the policy architectures whose initial networks get a column of their own.
fn check_outputs(dir: &Path, variants: &[&str], untrained: &[&str], iterations: usize) {
    let rows = csv_rows(&dir.join("coverage.csv"));
    assert_eq!(rows.len(), variants.len(), "one coverage row per run");
    for (row, variant) in rows.iter().zip(variants) {
        assert_eq!(&row[0], *variant);
        // The paper's metric is the mean of its three groups of dimensions (v, ω, g).
        let v: Vec<f64> = (5..9).map(|i| row[i].parse().unwrap()).collect();
        assert!((v[0] - (v[1] + v[2] + v[3]) / 3.0).abs() < 2e-4, "{row:?}");
        for v in row.iter().skip(5) {
            let v: f64 = v.parse().unwrap();
            assert!((0.0..=1.0).contains(&v), "coverage fraction {v}");
        }
    }
    let table = std::fs::read_to_string(dir.join("coverage.md")).unwrap();
    let header = table.lines().find(|l| l.starts_with("| %")).expect("a table header");
    for v in variants {
        assert!(header.contains(&variant_label(v)), "column {v} in {header}");
    }
    assert!(table.contains("command:") && table.contains("machine:") && table.contains("normalized"));
    assert!(table.contains("skills that fell") && table.contains("upright"));
    assert!(table.contains("skills flagged by the physics audit") && table.contains("skills that move"));
    assert!(table.contains("that travel (stay up, net world speed"));
    assert_png(&dir.join("reward_curves.png"));
    assert!(dir.join("reward_curves.svg").exists());
    assert_png(&dir.join("coverage.png"));
    assert_png(&dir.join("coverage_curves.png"));
    assert!(table.contains("Student's t"), "intervals: {table}");
    let untrained_columns: Vec<&str> = header
        .trim_end_matches(" |")
        .split(" | ")
        .filter(|c| c.starts_with("untrained"))
        .collect();
    let expected: Vec<String> = untrained
        .iter()
        .map(|a| format!("untrained {}", variant_label(a)))
        .collect();
    assert_eq!(
        untrained_columns, expected,
        "one untrained column per architecture: {header}"
    );
    let claims = std::fs::read_to_string(dir.parent().unwrap().join("claims.md")).unwrap();
    assert!(claims.contains("| claim | paper |"), "{claims}");
    check_galleries(dir, variants, &table);
    for v in variants {
        let run = dir.join("runs").join(format!("{v}-seed1"));
        assert_eq!(
            csv_rows(&run.join("log.csv")).len(),
            iterations,
            "{v}: one log row per iteration"
        );
        Config::from_file(&run.join("config.toml")).unwrap();
        let skills = std::fs::read_to_string(run.join("skills.md")).unwrap();
        assert_eq!(
            skills
                .lines()
                .filter(|l| l.starts_with("| ") && !l.starts_with("| skill"))
                .count(),
            2 * 4,
            "4 skills in the behaviour table and 4 in the physics audit: {skills}"
        );
        assert!(skills.contains("Physics audit"), "{skills}");
        let audit = csv_rows(&run.join("audit.csv"));
        assert_eq!(audit.len(), 4, "one audit row per skill");
        let ablation = dir.file_name().unwrap().to_str().unwrap();
        let curve = csv_rows(&run.join(format!("coverage_over_training-{ablation}.csv")));
        let iterations_measured: Vec<&str> = curve.iter().map(|r| r.get(0).unwrap()).collect();
        assert_eq!(
            iterations_measured,
            ["0", "1", "2"],
            "eval_every = 1: the untrained policy and every iteration"
        );
    }
}

/// Each variant's gallery (an animated GIF and a still strip), linked from coverage.md, where this
/// machine can render; MODSKILL_REQUIRE_RENDER=1 (CI) makes rendering required.
fn check_galleries(dir: &Path, variants: &[&str], table: &str) {
    if table.contains("skill galleries not drawn") {
        assert!(
            std::env::var_os("MODSKILL_REQUIRE_RENDER").is_none(),
            "MODSKILL_REQUIRE_RENDER is set but the report drew no gallery: {table}"
        );
        eprintln!("skipping the gallery checks: this machine cannot render");
        return;
    }
    for v in variants {
        let gif = std::fs::read(dir.join(format!("gallery/{v}.gif"))).unwrap();
        assert!(gif.starts_with(b"GIF89a") && gif.len() > 10_000, "{v}.gif");
        assert_png(&dir.join(format!("gallery/{v}-strip.png")));
        assert!(
            table.contains(&format!("(gallery/{v}.gif)")),
            "the table links {v}'s gallery"
        );
    }
}

#[test]
fn the_discriminator_ablation_runs_from_the_command_line() {
    let results = temp_results("ablation-discriminator");
    let run_ablation = |which: &str, extra: &[&str]| {
        let status = Command::new(env!("CARGO_BIN_EXE_modskill"))
            .args(["ablation", which, "--seeds", "1", "--config"])
            .arg(smoke())
            .arg("--results")
            .arg(results.path())
            .args(extra)
            .output()
            .unwrap();
        assert!(status.status.success(), "{}", String::from_utf8_lossy(&status.stderr));
        String::from_utf8_lossy(&status.stdout).to_string()
    };
    let run = |extra: &[&str]| run_ablation("discriminator", extra);
    run(&[]);
    let dir = results.join("discriminator");
    check_outputs(&dir, &["sd1", "sd2", "sd3", "md"], &["mlp"], 2);
    let table = std::fs::read_to_string(dir.join("coverage.md")).unwrap();
    assert!(
        table.contains("42.9") && table.contains("58.7"),
        "the paper's numbers beside ours"
    );

    let log = dir.join("runs/md-seed1/log.csv");
    let before = std::fs::read_to_string(&log).unwrap();
    let again = run(&[]);
    assert!(again.contains("trained before, skipped"), "{again}");
    assert_eq!(
        std::fs::read_to_string(&log).unwrap(),
        before,
        "a finished run is not retrained"
    );
    run(&["--report"]);
    compare_with_coverage_over_training(&dir, &results);

    // The policy ablation's MLP cell has MD's resolved config: it shares MD's run folder.
    let policy = run_ablation("policy", &[]);
    assert!(policy.contains("which it shares"), "{policy}");
    assert!(!results.join("policy/runs/mlp-seed1").exists(), "MLP was trained again");
    let rows = csv_rows(&results.join("policy/coverage.csv"));
    assert_eq!(&rows[0][0], "mlp");
    assert_eq!(&rows[0][2], "../discriminator/runs/md-seed1");
    let claims = std::fs::read_to_string(results.join("claims.md")).unwrap();
    assert!(
        claims.contains("OMoE − ") && claims.contains("MD − "),
        "both ablations' claims: {claims}"
    );
    sim_to_sim_on_a_damped_model(&dir.join("runs/md-seed1"), &results);
    let bad = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["ablation", "discriminator", "--only", "sd9", "--config"])
        .arg(smoke())
        .output()
        .unwrap();
    assert!(!bad.status.success());
    assert!(String::from_utf8_lossy(&bad.stderr).contains("sd9"));
}

/// `compare` over two of the ablation's runs: one table under shared bounds, reward curves, and
/// coverage over training from their snapshots, cached per comparison in each run folder.
fn compare_with_coverage_over_training(dir: &Path, results: &Path) {
    let out = results.join("budget/comparison.md");
    let runs = ["md", "sd1"].map(|v| dir.join(format!("runs/{v}-seed1")));
    let output = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .arg("compare")
        .args(runs.iter().flat_map(|r| [Path::new("--run"), r.as_path()]))
        .args(["--transfer", "cone=elliptic,impratio=100"])
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let table = std::fs::read_to_string(&out).unwrap();
    assert!(
        table.contains("coverage (paper's metric) (%)") && table.contains("md-seed1"),
        "{table}"
    );
    // Each run's transfer: its rows in the table, its files in the run folder.
    let transfer_rows = table
        .lines()
        .filter(|l| l.starts_with("| → elliptic-impratio100: "))
        .count();
    assert_eq!(transfer_rows, 5, "{table}");
    for run in &runs {
        let summary = std::fs::read_to_string(run.join("sim2sim-elliptic-impratio100/transfer_summary.csv")).unwrap();
        assert!(summary.starts_with("skills,moving_home,kept"), "{summary}");
    }
    let bad = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .arg("compare")
        .arg("--run")
        .arg(&runs[0])
        .args(["--transfer", "cone=round", "--out"])
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&bad.stderr);
    assert!(!bad.status.success() && stderr.contains("cone \"round\""), "{stderr}");
    assert_png(&results.join("budget/comparison-rewards.png"));
    assert_png(&results.join("budget/comparison-coverage.png"));
    assert_png(&results.join("budget/comparison-transfer.png"));
    for run in &runs {
        let caches: Vec<PathBuf> = std::fs::read_dir(run)
            .unwrap()
            .map(|e| e.unwrap().path())
            .filter(|p| {
                let name = p.file_name().unwrap().to_string_lossy();
                name.starts_with("coverage_over_training-compare-") && name.ends_with("-budget-comparison.csv")
            })
            .collect();
        assert_eq!(caches.len(), 1, "one cache of this comparison in {}", run.display());
        assert_eq!(
            csv_rows(&caches[0]).len(),
            3,
            "the untrained snapshot and both iterations"
        );
    }
    let twice = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .arg("compare")
        .arg("--run")
        .arg(&runs[0])
        .arg("--run")
        .arg(runs[0].join("."))
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&twice.stderr);
    assert!(
        !twice.status.success() && stderr.contains("are the same run"),
        "{stderr}"
    );
    // Runs of different N_k compare at one number of skills.
    let first = |k: &str| {
        Command::new(env!("CARGO_BIN_EXE_modskill"))
            .args(["compare", "--skills", k, "--run"])
            .arg(&runs[1])
            .arg("--out")
            .arg(results.join("budget/first-skills.md"))
            .output()
            .unwrap()
    };
    let two = first("2");
    assert!(two.status.success(), "{}", String::from_utf8_lossy(&two.stderr));
    let table = std::fs::read_to_string(results.join("budget/first-skills.md")).unwrap();
    assert!(table.contains("the first 2 skills'"), "{table}");
    assert!(table.contains("not written by this command"), "{table}");
    assert_eq!(
        csv_rows(&runs[1].join("audit.csv")).len(),
        4,
        "the run's own audit of all 4 skills is kept"
    );
    // Other [eval] settings (rollouts from the drop) leave the run's own audit alone, too.
    let own_audit = std::fs::read_to_string(runs[1].join("audit.csv")).unwrap();
    let own_skills = std::fs::read_to_string(runs[1].join("skills.md")).unwrap();
    let from_the_drop = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["compare", "--settle", "0", "--run"])
        .arg(&runs[1])
        .arg("--out")
        .arg(results.join("budget/from-the-drop.md"))
        .output()
        .unwrap();
    assert!(
        from_the_drop.status.success(),
        "{}",
        String::from_utf8_lossy(&from_the_drop.stderr)
    );
    let table = std::fs::read_to_string(results.join("budget/from-the-drop.md")).unwrap();
    assert!(table.contains("from the drop onto the ground"), "{table}");
    assert!(table.contains("not written by this command"), "{table}");
    assert_eq!(std::fs::read_to_string(runs[1].join("audit.csv")).unwrap(), own_audit);
    let eval = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["eval", "--settle", "0", "--run"])
        .arg(&runs[1])
        .output()
        .unwrap();
    assert!(eval.status.success(), "{}", String::from_utf8_lossy(&eval.stderr));
    let dropped = std::fs::read_to_string(runs[1].join("settle-0s/skills.md")).unwrap();
    assert!(dropped.contains("from the drop onto the ground"), "{dropped}");
    assert_eq!(std::fs::read_to_string(runs[1].join("skills.md")).unwrap(), own_skills);
    let negative = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["eval", "--settle=-1", "--run"])
        .arg(&runs[1])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&negative.stderr);
    assert!(
        !negative.status.success() && stderr.contains("--settle is -1"),
        "{stderr}"
    );
    let too_many = first("5");
    let stderr = String::from_utf8_lossy(&too_many.stderr);
    assert!(
        !too_many.status.success() && stderr.contains("eval.skills = 5") && stderr.contains("only 4 skills"),
        "{stderr}"
    );
}

#[test]
fn the_policy_ablation_writes_curves_coverage_and_parameter_counts() {
    let results = temp_results("ablation-policy");
    let base = Config::from_file(&smoke()).unwrap();
    let plan = AblationPlan {
        ablation: Ablation::Policy,
        base: base.clone(),
        config_label: "configs/smoke.toml".into(),
        seeds: 1,
        results: results.to_path_buf(),
        only: None,
        retrain: false,
    };
    train_cells(&plan, &AtomicBool::new(false)).unwrap();
    report(&plan).unwrap();
    let dir = results.join("policy");
    check_outputs(&dir, &["mlp", "moe", "omoe"], &["mlp", "moe", "omoe"], 2);
    let params = std::fs::read_to_string(dir.join("params.md")).unwrap();
    for arch in ["mlp", "moe", "omoe"] {
        assert!(params.contains(&format!("| {arch} |")), "{params}");
    }

    // Another budget over the same folders is another cell: refused, not resumed into them.
    let mut longer = base.clone();
    longer.train.iterations += 1;
    let refused = train_cells(
        &AblationPlan {
            base: longer,
            results: results.to_path_buf(),
            config_label: "a longer smoke".into(),
            ..plan.clone()
        },
        &AtomicBool::new(false),
    )
    .unwrap_err()
    .to_string();
    assert!(
        refused.contains("another config") && refused.contains("train.iterations") && refused.contains("--results"),
        "{refused}"
    );

    compare_over_seeds(&dir.join("runs"), &results);

    let one = AblationPlan {
        only: Some(("moe".into(), Some(1))),
        seeds: 2,
        ..plan
    };
    assert_eq!(one.cells(), vec![("moe", 1)]);
    assert!(one.run_dir("moe", 1).ends_with("policy/runs/moe-seed2"));
}

/// `eval --model` on the built-in A1 with passive joint damping and friction written into the
/// file: the same skills in both, a comparison per skill, and physics that really differ.
fn sim_to_sim_on_a_damped_model(run: &Path, results: &Path) {
    let model = results.join("a1_damped.xml");
    let xml = modskill::envs::built_in_mjcf("a1").unwrap().replace(
        "<joint armature=\"0.01\" damping=\"0\" frictionloss=\"0\"/>",
        "<joint armature=\"0.01\" damping=\"2\" frictionloss=\"0.5\"/>",
    );
    assert_ne!(
        xml,
        modskill::envs::built_in_mjcf("a1").unwrap(),
        "the test must change the model"
    );
    std::fs::write(&model, xml).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["eval", "--run"])
        .arg(run)
        .arg("--model")
        .arg(&model)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(
        stdout.contains("training physics") && stdout.contains("other physics"),
        "{stdout}"
    );
    let dir = run.join("sim2sim-a1_damped");
    let comparison = std::fs::read_to_string(dir.join("comparison.md")).unwrap();
    let (physics, transfer) = comparison.split_once("## Transfer").expect("a transfer section");
    let rows = table_rows(physics);
    assert_eq!(rows.len(), 4, "one comparison row per skill: {comparison}");
    assert_eq!(
        table_rows(transfer).len(),
        4,
        "one transfer row per skill: {comparison}"
    );
    assert!(dir.join("transfer.csv").exists() && dir.join("transfer_summary.csv").exists());
    assert!(comparison.contains("a1_damped.xml"), "{comparison}");
    // Damping and friction change what the same actions do: some skill's figures differ.
    assert!(
        rows.iter().any(|r| {
            let cells: Vec<&str> = r.split('|').collect();
            cells[2..6].iter().any(|c| {
                let pair: Vec<&str> = c.split(" / ").map(str::trim).collect();
                pair.len() == 2 && pair[0] != pair[1]
            })
        }),
        "the damped model gave the same figures as the training model: {comparison}"
    );
    assert_eq!(csv_rows(&dir.join("audit.csv")).len(), 4);
    let missing = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["eval", "--run"])
        .arg(run)
        .args(["--model", "/nonexistent/scene.xml"])
        .output()
        .unwrap();
    assert!(!missing.status.success());
    assert!(String::from_utf8_lossy(&missing.stderr).contains("/nonexistent/scene.xml"));
}

#[test]
fn an_interrupted_training_writes_its_checkpoint_and_exits_130() {
    let scratch = temp_results("interrupted");
    let dir = scratch.join("run");
    let mut child = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["train", "--config"])
        .arg(smoke())
        .args([
            "--set",
            "train.iterations=100000",
            "--set",
            "train.eval_every=0",
            "--out",
        ])
        .arg(&dir)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let log = dir.join("log.csv");
    let started = std::time::Instant::now();
    while std::fs::read_to_string(&log).map_or(0, |l| l.lines().count()) < 2 {
        if started.elapsed().as_secs() > 120 {
            child.kill().ok();
            panic!("no iteration logged in 2 minutes");
        }
        std::thread::sleep(std::time::Duration::from_millis(50));
    }
    // SAFETY: kill(2) on the child's pid, which it still is: the child is not yet waited for.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGINT) }, 0);
    let status = child.wait().unwrap();
    assert_eq!(status.code(), Some(130), "{status}");
    assert!(
        dir.join("checkpoint.bin").exists(),
        "the checkpoint was written on the way out"
    );
}

/// The body rows of the markdown tables in `text` (not their headers).
fn table_rows(text: &str) -> Vec<&str> {
    text.lines()
        .filter(|l| l.starts_with("| ") && !l.starts_with("| skill"))
        .collect()
}

/// `compare` of two variants with two seeds each (the policy ablation's runs, copied under seed
/// names): the over-seeds table, and each variant's difference to the first with its interval.
fn compare_over_seeds(runs: &Path, results: &Path) {
    let folder = results.join("over-seeds");
    let mut args = Vec::new();
    for (from, to) in [
        ("mlp", "a-seed1"),
        ("moe", "a-seed2"),
        ("omoe", "b-seed1"),
        ("mlp", "b-seed2"),
    ] {
        let (source, target) = (runs.join(format!("{from}-seed1")), folder.join(to));
        std::fs::create_dir_all(&target).unwrap();
        for file in ["policy.bin", "log.csv", "config.toml"] {
            std::fs::copy(source.join(file), target.join(file)).unwrap();
        }
        args.push("--run".to_string());
        args.push(target.display().to_string());
    }
    let out = folder.join("comparison.md");
    let output = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .arg("compare")
        .args(&args)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap();
    assert!(output.status.success(), "{}", String::from_utf8_lossy(&output.stderr));
    let table = std::fs::read_to_string(&out).unwrap();
    let (_, differences) = table.split_once("### Difference to a").expect("a difference table");
    let row = differences
        .lines()
        .find(|l| l.starts_with("| coverage (paper's metric) |"))
        .unwrap_or_else(|| panic!("{table}"));
    assert!(row.contains("resolved") || row.contains("inconclusive"), "{row}");
}
