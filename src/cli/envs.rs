//! `ferrogym envs`: what can be simulated, with specs and config fields (the registry's listing,
//! the same one the server's ListEnvs answers with).

use std::path::PathBuf;

use clap::Args;
use ferrogym::envs::registry::listing;
use ferrogym::envs::{EnvContext, EnvSpec, TensorSpec};

/// Arguments of `ferrogym envs`.
#[derive(Args, Debug)]
pub struct EnvsArgs {
    /// Models directory the envs load user models from.
    #[arg(long, default_value = "models")]
    pub models_dir: PathBuf,
    /// Print one JSON document instead of text.
    #[arg(long)]
    pub json: bool,
}

fn bounds(t: &TensorSpec, offset: usize, len: usize) -> String {
    let lo = t.low[offset..offset + len].iter().cloned().fold(f32::INFINITY, f32::min);
    let hi = t.high[offset..offset + len].iter().cloned().fold(f32::NEG_INFINITY, f32::max);
    if len == 0 {
        "—".into()
    } else {
        format!("[{lo}, {hi}]")
    }
}

fn print_tensor(t: &TensorSpec) {
    println!("  {} {:?}:", t.name, t.shape);
    for f in &t.fields {
        println!(
            "    {:<14} [{:>3}..{:>3})  {:<16} {}",
            f.name,
            f.offset,
            f.offset + f.len,
            bounds(t, f.offset, f.len),
            f.doc
        );
    }
}

fn print_spec(spec: &EnvSpec) {
    print_tensor(&spec.observation);
    print_tensor(&spec.action);
    println!("  info:");
    for i in &spec.info {
        let unit = if i.unit.is_empty() { String::new() } else { format!(" [{}]", i.unit) };
        let tag = if i.reward_term { " (reward term)" } else { "" };
        println!("    {:<22} {}{unit}{tag}", i.name, i.doc);
    }
    println!(
        "  control period {} s ({} physics steps), episode limit {} steps",
        spec.control_period_s, spec.physics_steps_per_step, spec.max_episode_steps
    );
}

/// Runs the command.
pub fn run(args: EnvsArgs) -> anyhow::Result<()> {
    let listing = listing(&EnvContext::new(&args.models_dir));
    if args.json {
        let docs: Vec<serde_json::Value> = listing
            .iter()
            .map(|e| {
                serde_json::json!({
                    "id": e.id,
                    "summary": e.summary,
                    "config": e.config,
                    "default_spec": e.default_spec.as_ref().ok(),
                    "default_spec_error": e.default_spec.as_ref().err().map(|e| e.to_string()),
                    "eval_scenarios": e.scenarios,
                })
            })
            .collect();
        println!("{}", serde_json::to_string_pretty(&docs)?);
        return Ok(());
    }
    for e in &listing {
        println!("{} — {}", e.id, e.summary);
        match &e.default_spec {
            Ok(spec) => {
                println!("  spec with the default config:");
                print_spec(spec);
            }
            Err(err) => println!("  (spec with the default config unavailable: {err})"),
        }
        println!("  config fields:");
        for f in &e.config {
            println!("    {:<22} {:<14} default {:<24} [{}]", f.name, f.type_name, f.default.to_string(), f.unit);
            println!("        {}", f.doc);
            if !f.choices.is_empty() {
                println!("        one of: {}", f.choices.join(", "));
            }
        }
        println!("  eval scenarios (`ferrogym eval --scenario`): {}", e.scenarios.join(", "));
        println!();
    }
    Ok(())
}
