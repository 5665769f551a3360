use super::*;

fn study(text: &str) -> anyhow::Result<Study> {
    let s: Study = toml::from_str(text)?;
    s.check()?;
    Ok(s)
}

const GRID: &str = r#"
    env = "panda-reach"
    [base]
    sessions = 2
    env = { dynamics = "paper", task = "task1" }
    [[axis]]
    name = "task"
    values = [{ label = "t1" }, { label = "t3", env = { task = "task3" } }]
    [[axis]]
    name = "gc"
    values = [{ label = "gc", env = { gravity_compensation = "zero-gravity" }, preset = "002-ppo2-gc" },
              { label = "nogc", env = { gravity_compensation = "off" }, preset = "002-ppo2-nogc" }]
    [[rule]]
    when = { task = "t3" }
    total_steps = 400
    [[rule]]
    when = { task = "t3", gc = "nogc" }
    total_steps = 800
    hp = { learning_rate = 1e-4 }
    [[figure]]
    name = "f"
    rows = "task"
    series = "gc"
"#;

#[test]
fn cells_are_the_product_in_axis_order_with_settings_layered() {
    let cells = study(GRID).unwrap().cells();
    let names: Vec<&str> = cells.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(names, ["t1-gc", "t1-nogc", "t3-gc", "t3-nogc"]);
    assert_eq!(cells[0].env["task"].as_str(), Some("task1"));
    assert_eq!(cells[2].env["task"].as_str(), Some("task3"), "the axis value replaces base");
    assert_eq!(cells[1].env["gravity_compensation"].as_str(), Some("off"));
    assert_eq!(cells[1].preset.as_deref(), Some("002-ppo2-nogc"));
    assert_eq!(cells.iter().map(|c| c.total_steps).collect::<Vec<_>>(), [None, None, Some(400), Some(800)]);
    assert!(cells[3].hp.contains_key("learning_rate") && !cells[2].hp.contains_key("learning_rate"));
    assert!(cells.iter().all(|c| c.sessions == 2));
}

#[test]
fn train_args_encode_env_values_as_json_and_trainer_values_as_toml() {
    let cells = study(GRID).unwrap().cells();
    let args = cells[3].train_args("panda-reach", 7, 30000.0, Path::new("/o"));
    let joined = args.join(" ");
    assert!(joined.starts_with("train panda-reach --preset 002-ppo2-nogc --set dynamics=\"paper\""), "{joined}");
    assert!(joined.contains("--set task=\"task3\""));
    assert!(joined.contains("--hp learning_rate=0.0001"));
    assert!(joined.ends_with("--total-steps 800 --sessions 2 --seed 7 --target-return 30000 --out /o/t3-nogc"));
}

#[test]
fn bad_studies_are_refused_with_the_reason() {
    let err = |text: &str| format!("{:#}", study(text).unwrap_err());
    let head = "env = \"x\"\n[[axis]]\nname = \"a\"\nvalues = [{ label = \"p\" }, { label = \"q\" }]\n";
    assert!(err(&format!("{head}[[rule]]\nwhen = {{ b = \"p\" }}\n")).contains("no axis \"b\""));
    assert!(err(&format!("{head}[[rule]]\nwhen = {{ a = \"r\" }}\n")).contains("no label \"r\""));
    assert!(err("env = \"x\"\n[[axis]]\nname = \"a\"\nvalues = []\n").contains("no values"));
    assert!(err("env = \"x\"\n[[axis]]\nname = \"a\"\nvalues = [{ label = \"a/b\" }]\n").contains("only letters"));
    assert!(
        err("env = \"x\"\n[[axis]]\nname = \"a\"\nvalues = [{ label = \"p\" }, { label = \"p\" }]\n").contains("twice")
    );
    let two = format!("{head}[[axis]]\nname = \"b\"\nvalues = [{{ label = \"u\" }}, {{ label = \"v\" }}]\n");
    assert!(err(&format!("{two}[[figure]]\nname = \"f\"\nseries = \"a\"\n")).contains("axis \"b\" has 2 values"));
    assert!(study(&format!("{two}[[figure]]\nname = \"f\"\nseries = \"a\"\nwhere = {{ b = \"u\" }}\n")).is_ok());
    assert!(err(&format!("{head}[[figure]]\nname = \"f\"\nseries = \"a\"\nrows = \"a\"\n")).contains("twice"));
    assert!(err(&format!("{head}sesions = 3\n")).contains("unknown field"));
}
