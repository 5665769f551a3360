//! Helpers shared by the integration tests.
#![allow(dead_code)]

pub mod server;

use std::path::PathBuf;

/// Runs the `ferrogym` binary from the repository root and returns what it did.
pub fn ferrogym(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_ferrogym"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run ferrogym")
}

/// Runs `ferrogym`, asserts it succeeded (printing its output otherwise) and returns its stdout.
pub fn ferrogym_ok(args: &[&str]) -> String {
    let out = ferrogym(args);
    assert!(
        out.status.success(),
        "{args:?}: {}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).to_string()
}

/// The repository's models directory.
pub fn models_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("models")
}

/// A free body (sphere, 1 kg) in gravity with nothing to hit: for free-fall closed forms.
pub const FREE_FALL_XML: &str = r#"
<mujoco>
  <option timestep="0.001" gravity="0 0 -9.81" integrator="Euler"/>
  <worldbody>
    <body name="ball" pos="0 0 10">
      <freejoint/>
      <geom type="sphere" size="0.1" mass="1" contype="0" conaffinity="0"/>
    </body>
  </worldbody>
</mujoco>"#;

/// A cart (1 kg) on a slider carrying a point-like mass m = 0.5 kg at l = 0.8 m on a hinge about
/// y: M(q) and G(q) have closed forms.
pub const CART_POINT_MASS_XML: &str = r#"
<mujoco>
  <option timestep="0.002" gravity="0 0 -9.81"/>
  <worldbody>
    <body name="cart">
      <joint name="slider" type="slide" axis="1 0 0"/>
      <geom type="box" size="0.1 0.1 0.1" mass="1" contype="0" conaffinity="0"/>
      <body name="arm">
        <joint name="hinge" type="hinge" axis="0 1 0"/>
        <body name="tip" pos="0 0 0.8">
          <geom type="sphere" size="0.01" mass="0.5" contype="0" conaffinity="0"/>
          <site name="tip_site"/>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <motor joint="slider" ctrllimited="true" ctrlrange="-20 20"/>
    <motor joint="hinge" ctrllimited="true" ctrlrange="-5 5"/>
  </actuator>
</mujoco>"#;

/// Many small boxes stacked on a floor: lots of contacts.
pub fn box_pile_xml(n: usize, size_elem: &str) -> String {
    let mut bodies = String::new();
    for i in 0..n {
        let x = (i % 5) as f64 * 0.05;
        let z = 0.03 + (i / 5) as f64 * 0.041;
        bodies.push_str(&format!(
            r#"<body pos="{x} 0 {z}"><freejoint/><geom type="box" size="0.02 0.02 0.02" mass="0.1"/></body>"#
        ));
    }
    format!(r#"<mujoco>{size_elem}<worldbody><geom type="plane" size="2 2 0.1"/>{bodies}</worldbody></mujoco>"#)
}
