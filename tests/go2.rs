//! A second robot from a robot file, with no Rust of its own: the built-in Go2 checks, trains,
//! evaluates (coverage, physics audit against its per-joint limits), exports and runs an ablation
//! cell from the command line, and a Menagerie-style Go2 MJCF loads through `--model`.

use modskill::scratch::ScratchDir;
use std::path::{Path, PathBuf};
use std::process::Command;

fn smoke() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/smoke.toml")
}

fn temp_dir(name: &str) -> ScratchDir {
    ScratchDir::new(&format!("go2-{name}")).unwrap()
}

fn modskill(args: &[&str]) -> String {
    let out = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(args)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "modskill {args:?}: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

fn path(p: &Path) -> &str {
    p.to_str().unwrap()
}

#[test]
fn the_go2_checks_trains_evaluates_exports_and_runs_an_ablation_cell() {
    let check = modskill(&["check", "--robot", "go2", "--envs", "4"]);
    assert!(check.contains("robot: go2") && check.contains("15.206 kg"), "{check}");
    assert!(check.contains("→ stands"), "{check}");
    assert!(check.contains("[23.7, 23.7, 45.43"), "per-joint limits: {check}");

    let run = temp_dir("run");
    modskill(&[
        "train",
        "--config",
        path(&smoke()),
        "--robot",
        "go2",
        "--out",
        path(&run),
    ]);
    let config = std::fs::read_to_string(run.join("config.toml")).unwrap();
    assert!(config.contains("robot = \"go2\""), "{config}");
    assert!(
        config.contains("45.43"),
        "the resolved config names the Go2's motors: {config}"
    );

    modskill(&["eval", "--run", path(&run)]);
    let skills = std::fs::read_to_string(run.join("skills.md")).unwrap();
    assert!(skills.contains("the built-in go2 model"), "{skills}");
    assert!(
        skills.contains("[30.1, 30.1, 15.7"),
        "audited against its own limits: {skills}"
    );
    let audit = std::fs::read_to_string(run.join("audit.csv")).unwrap();
    assert!(audit.lines().next().unwrap().contains("steps_per_s_RL"), "{audit}");
    assert_eq!(audit.lines().count(), 1 + 4, "one row per skill");

    let export = temp_dir("export");
    modskill(&["export", "--run", path(&run), "--out", path(&export)]);
    let spec: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(export.join("policy.json")).unwrap()).unwrap();
    assert_eq!(spec["robot"], "go2");
    assert_eq!(spec["motor"]["effort_limit_nm"][2], 45.43);
    assert_eq!(spec["motor"]["velocity_limit_rad_s"][0], 30.1);
    assert_eq!(spec["joint_order"][11], "RL_calf_joint");

    let results = temp_dir("ablation");
    modskill(&[
        "ablation",
        "discriminator",
        "--config",
        path(&smoke()),
        "--robot",
        "go2",
        "--only",
        "sd1",
        "--seed",
        "0",
        "--results",
        path(&results),
    ]);
    let cell = std::fs::read_to_string(results.join("discriminator/runs/sd1-seed1/config.toml")).unwrap();
    assert!(cell.contains("robot = \"go2\""), "{cell}");
}

#[test]
fn a_menagerie_style_go2_loads_through_model_with_its_robot_file() {
    // Menagerie's naming (root body `base`, foot geoms FR/FL/RR/RL) and its physics style: position
    // servos in another actuator order, passive damping and friction, an elliptic cone.
    let dir = temp_dir("menagerie");
    std::fs::create_dir_all(&dir).unwrap();
    let built_in = modskill::envs::built_in_mjcf("go2").unwrap();
    let (head, actuators) = built_in.split_once("<actuator>").unwrap();
    let (actuators, tail) = actuators.split_once("</actuator>").unwrap();
    let reversed: Vec<String> = actuators
        .lines()
        .filter(|l| l.contains("<motor"))
        .rev()
        .map(|l| l.replace("<motor ", "<position kp=\"30\" "))
        .collect();
    let xml = format!("{head}<actuator>\n{}\n  </actuator>{tail}", reversed.join("\n"))
        .replace(
            "<joint armature=\"0.01\" damping=\"0\" frictionloss=\"0\"/>",
            "<joint armature=\"0.01\" damping=\"2\" frictionloss=\"0.2\"/>",
        )
        .replace("cone=\"pyramidal\"", "cone=\"elliptic\" impratio=\"100\"");
    assert!(
        xml.contains("damping=\"2\"") && xml.contains("elliptic"),
        "the test must change the model"
    );
    let model = dir.join("go2_menagerie_style.xml");
    std::fs::write(&model, xml).unwrap();
    let check = modskill(&["check", "--robot", "go2", "--model", path(&model), "--envs", "2"]);
    assert!(
        check.contains("go2_menagerie_style.xml") && check.contains("cone elliptic"),
        "{check}"
    );
    assert!(
        check.contains("→ stands"),
        "our PD drives the servos in the robot file's joint order: {check}"
    );

    // A third robot is a robot file and its MJCF, named by path: here the Go2's under another name.
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("robots");
    let mybot = dir.join("mybot.toml");
    let file = std::fs::read_to_string(repo.join("go2.toml")).unwrap();
    std::fs::write(
        &mybot,
        file.replace("name = \"go2\"", "name = \"mybot\"")
            .replace("go2.xml", "mybot.xml"),
    )
    .unwrap();
    std::fs::copy(repo.join("go2.xml"), dir.join("mybot.xml")).unwrap();
    let check = modskill(&["check", "--robot", path(&mybot), "--envs", "2"]);
    assert!(
        check.contains("robot: mybot") && check.contains("mybot.xml") && check.contains("→ stands"),
        "{check}"
    );

    // A robot file that names a body the model does not have is refused by name.
    let robot = dir.join("wrong.toml");
    let go2 = std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("robots/go2.toml")).unwrap();
    std::fs::write(&robot, go2.replace("trunk = \"base\"", "trunk = \"torso\"")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_modskill"))
        .args(["check", "--robot", path(&robot), "--model", path(&model)])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("`torso`") && err.contains("wrong.toml"),
        "{err}"
    );
}
