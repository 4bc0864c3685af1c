//! The rows of one step while they are drawn: each row's head and tail entity and its relations,
//! the soft rows' margins, the step's virtual points, and where the extra rows of each kind begin.

/// A virtual task point: raw features and its family.
pub(super) type VirtualTask = (Vec<f64>, usize);

/// An entity a row names: a real sample, a skill, or one of the step's virtual points.
#[derive(Clone, Copy)]
pub(super) enum Ent {
    Env(u32),
    Task(u32),
    Skill(u32),
    VirtualEnv(u32),
    VirtualTask(u32),
}

/// The rows drawn so far, in the order of [`super::StepBatch`].
pub(super) struct Rows {
    pub batch: usize,
    pub ents: Vec<(Ent, Ent)>,
    pub rel_w: Vec<u32>,
    pub rel_d: Vec<u32>,
    pub soft_margin: Vec<f32>,
    pub soft_virtual: Vec<f32>,
    /// Virtual env points (normalised features).
    pub venv: Vec<Vec<f64>>,
    pub vtask: Vec<VirtualTask>,
    pub rival_anchor: Vec<u32>,
    pub mirror: Vec<u32>,
    pub twin: Vec<u32>,
}

impl Rows {
    /// Room for the eight kinds of `batch` rows, with the step's pools of virtual points.
    pub fn new(batch: usize, (venv, vtask): (Vec<Vec<f64>>, Vec<VirtualTask>)) -> Rows {
        let rows = 8 * batch;
        Rows {
            batch,
            ents: Vec::with_capacity(rows),
            rel_w: Vec::with_capacity(rows),
            rel_d: Vec::with_capacity(rows),
            soft_margin: Vec::with_capacity(2 * batch),
            soft_virtual: Vec::with_capacity(2 * batch),
            venv,
            vtask,
            rival_anchor: Vec::new(),
            mirror: Vec::new(),
            twin: Vec::new(),
        }
    }

    /// Adds the row `(h, w, d, t)`: head `h` scored against tail `t` with relation vectors `w` and
    /// `d`.
    #[inline]
    pub fn push(&mut self, h: Ent, w: u32, d: u32, t: Ent) {
        self.ents.push((h, t));
        self.rel_w.push(w);
        self.rel_d.push(d);
    }
}
