//! The material rules the solver asks a law to apply to its stress and its stored state: what
//! happens to tension, and what is kept of a strain beyond the fitted range. They are scene
//! settings; the law applies them (`ConstitutiveLaw::carried_stress`,
//! `ConstitutiveLaw::project_state`), so the SPH equations hold no law-specific rule.

/// What the solver does with tensile stress from the law. A granular packing cannot carry
/// tension, but Eqs. 15-20 evaluated literally give tension whenever a packing above rho_0 is
/// stretched; left in, it makes beds arch over an open slit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Tension {
    /// Keep the law's stress as it is.
    Allow,
    /// Clip tensile principal stresses to zero (compression positive: negative eigenvalues),
    /// keeping the principal directions (default).
    #[default]
    Cutoff,
}

/// What the solver keeps of a strain that grows beyond the law's fitted range.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum StrainMemory {
    /// Scale the stored strain back to the top of the fitted |E| range after every step
    /// (direction kept): the law gives the same stress there (it clamps its argument), and a
    /// region that is sheared without ever loosening below rho_0 (a heap's toe sliding on a
    /// plate, a shear band) keeps a bounded memory, as a granular material at its critical
    /// state does, instead of an Almansi strain that grows like the shear squared.
    #[default]
    CapAtFittedRange,
    /// Keep the transported strain as it is (the watchdog stops runaway growth).
    Unbounded,
}

/// The rules of one solver, passed to the law's carried-stress and projection calls.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct MaterialRules {
    /// Tension treatment of the stress.
    pub tension: Tension,
    /// What is kept of a strain beyond the fitted range.
    pub strain_memory: StrainMemory,
}
