//! A `randomise` table resolved against one env's model and observation: the elements each
//! entry draws for, their nominal values, the checks that every draw keeps the model valid, and
//! applying a set of draws to a model.

use std::ops::Range;

use super::{config_error, Dist, Entry, Op, Quantity, RandomiseSpec, MAX_ACTION_DELAY};
use crate::envs::TensorSpec;
use crate::mujoco::{JointKind, Model, ObjKind, BIAS_PARAMS, GAIN_PARAMS};
use crate::rng::EnvRng;
use crate::Result;

/// One model element a per-episode entry draws for.
#[derive(Clone, Debug)]
struct Element {
    /// Index into the plan's entries.
    entry: usize,
    /// Its info name, `randomise/QUANTITY:NAME`.
    info_name: String,
    /// Body, geom, first dof, actuator or axis index.
    slot: usize,
    /// The model's values the draw combines with (per quantity: see [`Plan::apply`]).
    nominal: Vec<f64>,
}

/// Additive noise on one observation field, drawn every step.
#[derive(Clone, Debug)]
pub struct ObsNoise {
    /// The distribution of each element's noise.
    pub dist: Dist,
    /// The field's elements in the observation.
    pub range: Range<usize>,
}

/// A table resolved against one env: what is drawn at reset, what every step.
#[derive(Clone, Debug)]
pub struct Plan {
    entries: Vec<Entry>,
    elements: Vec<Element>,
    /// Additive noise per observation field.
    pub obs_noise: Vec<ObsNoise>,
    /// The action-delay entry, if any: its index among the per-episode draws.
    pub delay_draw: Option<usize>,
    /// The largest delay the table can draw (agent steps).
    pub max_delay: u32,
}

/// The unit a quantity's values carry.
fn unit(q: Quantity) -> &'static str {
    match q {
        Quantity::BodyMass => "kg",
        Quantity::BodyInertia => "kg·m²",
        Quantity::Gravity => "m/s²",
        Quantity::Timestep => "s",
        Quantity::ActionDelay => "agent steps",
        _ => "",
    }
}

fn dofs(kind: JointKind) -> usize {
    match kind {
        JointKind::Free => 6,
        JointKind::Ball => 3,
        JointKind::Slide | JointKind::Hinge => 1,
    }
}

impl Plan {
    /// Resolves `spec` against `model` and the env's `observation`: each entry's elements (all of
    /// their kind, or the one named), with their nominal values; checks that every draw the
    /// distribution can make leaves each value valid.
    ///
    /// # Errors
    /// [`crate::Error::InvalidConfig`] for an unknown name, two entries that cover the same
    /// element, or a draw that could make a value invalid (a mass ≤ 0, a negative damping, …).
    pub fn new(env: &str, spec: &RandomiseSpec, model: &Model, observation: &TensorSpec) -> Result<Plan> {
        let mut plan = Plan {
            entries: spec.entries.clone(),
            elements: Vec::new(),
            obs_noise: Vec::new(),
            delay_draw: None,
            max_delay: 0,
        };
        for (i, e) in spec.entries.iter().enumerate() {
            let err = |m: String| config_error(env, format!("{}: {m}", e.key));
            let q = e.quantity;
            if q == Quantity::ObsNoise {
                let fields: Vec<_> = match &e.target {
                    None => observation.fields.iter().collect(),
                    Some(t) => {
                        let f = observation.fields.iter().find(|f| &f.name == t).ok_or_else(|| {
                            let names: Vec<&str> = observation.fields.iter().map(|f| f.name.as_str()).collect();
                            err(format!("the observation has no field {t:?}; its fields: {}", names.join(", ")))
                        })?;
                        vec![f]
                    }
                };
                for f in fields {
                    let range = f.offset..f.offset + f.len;
                    if plan.obs_noise.iter().any(|n| n.range.start < range.end && range.start < n.range.end) {
                        return Err(err(format!("field {:?} already has an obs_noise entry", f.name)));
                    }
                    plan.obs_noise.push(ObsNoise { dist: e.dist, range });
                }
                continue;
            }
            if q == Quantity::ActionDelay {
                let (lo, hi) = e.dist.support();
                if !(lo >= 0.0 && hi <= f64::from(MAX_ACTION_DELAY)) {
                    return Err(err(format!(
                        "draws span [{lo}, {hi}]; an action delay must lie in [0, {MAX_ACTION_DELAY}] agent steps (clip a normal with low/high)"
                    )));
                }
                plan.delay_draw = Some(plan.elements.len());
                plan.max_delay = hi.round() as u32;
                plan.elements.push(Element {
                    entry: i,
                    info_name: format!("randomise/{}", e.key),
                    slot: 0,
                    nominal: vec![0.0],
                });
                continue;
            }
            for (slot, name, nominal) in elements_of(model, q, e.target.as_deref()).map_err(err)? {
                if let Some(other) =
                    plan.elements.iter().find(|x| plan.entries[x.entry].quantity == q && x.slot == slot)
                {
                    return Err(err(format!("{name:?} is already drawn by {}", plan.entries[other.entry].key)));
                }
                check_values(q, e.op, &e.dist, &nominal).map_err(|m| err(format!("{name:?}: {m}")))?;
                let info_name = match q {
                    Quantity::Timestep => "randomise/timestep".to_string(),
                    _ => format!("randomise/{}:{name}", q.name()),
                };
                plan.elements.push(Element { entry: i, info_name, slot, nominal });
            }
        }
        Ok(plan)
    }

    /// The per-episode draws, one per element: their info names, units and docs.
    pub fn info_fields(&self) -> impl Iterator<Item = (String, String, &'static str)> + '_ {
        self.elements.iter().map(move |el| {
            let e = &self.entries[el.entry];
            let doc = format!("the episode's draw for {} (op {}; {:?})", e.key, e.op.name(), e.dist);
            let unit = if e.op == Op::Scale { "×" } else { unit(e.quantity) };
            (el.info_name.clone(), doc, unit)
        })
    }

    /// Number of per-episode draws.
    pub fn draw_count(&self) -> usize {
        self.elements.len()
    }

    /// True when some draw changes the model (not only the observation or the action timing).
    pub fn changes_model(&self) -> bool {
        self.elements.iter().any(|el| self.entries[el.entry].quantity != Quantity::ActionDelay)
    }

    /// Draws one episode's values into `out` (one per element, in order).
    pub fn draw(&self, rng: &mut EnvRng, out: &mut [f64]) {
        for (el, o) in self.elements.iter().zip(out) {
            *o = self.entries[el.entry].dist.sample(rng);
        }
    }

    /// The action delay the draws give (agent steps).
    pub fn delay(&self, draws: &[f64]) -> u32 {
        self.delay_draw.map_or(0, |i| (draws[i].round().max(0.0) as u32).min(self.max_delay))
    }

    /// Checks restored draws: one per element, each inside its distribution's support.
    ///
    /// # Errors
    /// A message naming the first draw out of place.
    pub fn check_draws(&self, draws: &[f64]) -> std::result::Result<(), String> {
        if draws.len() != self.elements.len() {
            return Err(format!("{} randomisation draws, this env makes {}", draws.len(), self.elements.len()));
        }
        for (el, d) in self.elements.iter().zip(draws) {
            let (lo, hi) = self.entries[el.entry].dist.support();
            if !(lo..=hi).contains(d) {
                return Err(format!("draw {d} for {} is outside [{lo}, {hi}]", el.info_name));
            }
        }
        Ok(())
    }

    /// Sets every drawn quantity of `model` from its nominal value and the draw.
    pub fn apply(&self, model: &mut Model, draws: &[f64]) {
        let mut gravity = model.gravity();
        for (el, &d) in self.elements.iter().zip(draws) {
            let e = &self.entries[el.entry];
            let op = e.op;
            let n = &el.nominal;
            let s = el.slot;
            match e.quantity {
                Quantity::BodyMass => {
                    let mass = op.apply(n[0], d);
                    model.body_mass_mut()[s] = mass;
                    for (dst, i) in model.body_inertia_mut()[3 * s..3 * s + 3].iter_mut().zip(&n[1..4]) {
                        *dst = i * mass / n[0];
                    }
                }
                Quantity::BodyInertia => {
                    for (dst, i) in model.body_inertia_mut()[3 * s..3 * s + 3].iter_mut().zip(&n[..3]) {
                        *dst = op.apply(*i, d);
                    }
                }
                Quantity::GeomFriction => model.geom_friction_mut()[3 * s] = op.apply(n[0], d),
                Quantity::JointDamping => set_dofs(model.dof_damping_mut(), s, n, op, d),
                Quantity::JointArmature => set_dofs(model.dof_armature_mut(), s, n, op, d),
                Quantity::JointFrictionloss => set_dofs(model.dof_frictionloss_mut(), s, n, op, d),
                Quantity::ActuatorGain => {
                    let gain = op.apply(n[0], d);
                    model.actuator_gainprm_mut()[GAIN_PARAMS * s] = gain;
                    // A servo's bias terms are −kp (position) or −kv (velocity): they follow it.
                    for k in 1..3 {
                        if n[0] != 0.0 && n[k] == -n[0] {
                            model.actuator_biasprm_mut()[BIAS_PARAMS * s + k] = -gain;
                        }
                    }
                }
                Quantity::Gravity => gravity[s] = op.apply(n[0], d),
                Quantity::Timestep => model.set_timestep(op.apply(n[0], d)),
                Quantity::ObsNoise | Quantity::ActionDelay => {}
            }
        }
        model.set_gravity(gravity);
    }
}

fn set_dofs(values: &mut [f64], first: usize, nominal: &[f64], op: Op, d: f64) {
    for (k, n) in nominal.iter().enumerate() {
        values[first + k] = op.apply(*n, d);
    }
}

/// The elements of quantity `q` (`(slot, name, nominal values)`): the named one, or all.
fn elements_of(
    model: &Model,
    q: Quantity,
    target: Option<&str>,
) -> std::result::Result<Vec<(usize, String, Vec<f64>)>, String> {
    let named = |kind: ObjKind, i: usize| model.name_of(kind, i).unwrap_or_else(|| format!("{}{i}", kind.name()));
    let find = |kind: ObjKind, t: &str| -> std::result::Result<usize, String> {
        let id = match kind {
            ObjKind::Body => model.body(t).map(|b| b.index()),
            ObjKind::Geom => model.geom(t).map(|g| g.index()),
            ObjKind::Joint => model.joint(t).map(|j| j.index()),
            _ => model.actuator(t).map(|a| a.index()),
        };
        id.map_err(|e| e.to_string())
    };
    let indices = |kind: ObjKind, count: usize, first: usize| -> std::result::Result<Vec<usize>, String> {
        match target {
            Some(t) => Ok(vec![find(kind, t)?]),
            None => Ok((first..count).collect()),
        }
    };
    let mut out = Vec::new();
    match q {
        Quantity::BodyMass | Quantity::BodyInertia => {
            for b in indices(ObjKind::Body, model.nbody(), 1)? {
                let mass = model.body_mass_all()[b];
                if mass <= 0.0 {
                    if target.is_some() {
                        return Err(format!("body {:?} has no mass to randomise", named(ObjKind::Body, b)));
                    }
                    continue;
                }
                let inertia = &model.body_inertia()[3 * b..3 * b + 3];
                let nominal = if q == Quantity::BodyMass { [&[mass][..], inertia].concat() } else { inertia.to_vec() };
                out.push((b, named(ObjKind::Body, b), nominal));
            }
        }
        Quantity::GeomFriction => {
            for g in indices(ObjKind::Geom, model.ngeom(), 0)? {
                out.push((g, named(ObjKind::Geom, g), vec![model.geom_friction()[3 * g]]));
            }
        }
        Quantity::JointDamping | Quantity::JointArmature | Quantity::JointFrictionloss => {
            let all = match q {
                Quantity::JointDamping => model.dof_damping(),
                Quantity::JointArmature => model.dof_armature(),
                _ => model.dof_frictionloss(),
            };
            for j in indices(ObjKind::Joint, model.njnt(), 0)? {
                let joint = model.joints().nth(j).expect("joint index in range");
                let first = model.joint_dofadr(joint);
                let n = dofs(model.joint_kind(joint));
                out.push((first, named(ObjKind::Joint, j), all[first..first + n].to_vec()));
            }
        }
        Quantity::ActuatorGain => {
            for a in indices(ObjKind::Actuator, model.nu(), 0)? {
                let g = model.actuator_gainprm()[GAIN_PARAMS * a];
                let b = &model.actuator_biasprm()[BIAS_PARAMS * a..BIAS_PARAMS * a + 3];
                out.push((a, named(ObjKind::Actuator, a), vec![g, b[1], b[2]]));
            }
        }
        Quantity::Gravity => {
            let g = model.gravity();
            let axes: Vec<usize> = match target {
                None => vec![0, 1, 2],
                Some("x") => vec![0],
                Some("y") => vec![1],
                Some("z") => vec![2],
                Some(t) => return Err(format!("gravity's elements are the axes x, y and z, got {t:?}")),
            };
            out.extend(axes.into_iter().map(|k| (k, ["x", "y", "z"][k].to_string(), vec![g[k]])));
        }
        Quantity::Timestep => out.push((0, "timestep".into(), vec![model.timestep()])),
        Quantity::ObsNoise | Quantity::ActionDelay => unreachable!("handled by Plan::new"),
    }
    if out.is_empty() {
        return Err(format!("the model has no {} to randomise", q.what()));
    }
    Ok(out)
}

/// Checks that every draw in the distribution's support keeps each of `nominal`'s values valid
/// (the ops are monotone in the draw, so the support's ends decide).
fn check_values(q: Quantity, op: Op, dist: &Dist, nominal: &[f64]) -> std::result::Result<(), String> {
    let Some((bound, inclusive)) = q.lower_bound() else { return Ok(()) };
    let (lo, hi) = dist.support();
    // For a mass or inertia only the first value decides whether set/add stay positive; the
    // others follow it by ratio (body_mass) or are scaled only (body_inertia).
    let checked: &[f64] = if q == Quantity::BodyMass { &nominal[..1] } else { nominal };
    for &n in checked {
        for d in [lo, hi] {
            let v = op.apply(n, d);
            let ok = if inclusive { v >= bound } else { v > bound };
            if !ok {
                let rel = if inclusive { "≥" } else { ">" };
                let hint =
                    if d.is_infinite() { " (normal draws are unbounded: clip them with low and high)" } else { "" };
                return Err(format!(
                    "a draw of {d} ({} of the model's {n}) gives {v}, but {} must be {rel} {bound}{hint}",
                    op.name(),
                    q.what()
                ));
            }
        }
    }
    Ok(())
}
