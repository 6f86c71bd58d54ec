//! Particle storage: one struct of arrays, each field declared once.
//!
//! The table in `particle_fields!` below is the single declaration of every
//! per-particle field: its name, unit and whether it is written to output.
//! Every field is permuted by the Morton sort and belongs to the state that a
//! checkpoint stores; per-step scratch arrays live in `step::Scratch`, not here.

/// What a particle is. Stored as `u32` in the `kind` field.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
#[repr(u32)]
pub enum Kind {
    /// Incompressible fluid: moved by the projection step.
    Fluid = 0,
    /// Rigid wall: velocity prescribed, takes part in continuity and the pressure step.
    Wall = 1,
    /// Elastic solid (hypo-elastic, Gray et al. 2001).
    Solid = 2,
    /// Fluid in an inlet buffer: velocity prescribed (`boundary::open`).
    Inlet = 3,
    /// Fluid in an outlet buffer: pressure zero, velocity extrapolated.
    Outlet = 4,
}

impl Kind {
    pub fn from_u32(k: u32) -> Kind {
        match k {
            0 => Kind::Fluid,
            1 => Kind::Wall,
            3 => Kind::Inlet,
            4 => Kind::Outlet,
            _ => Kind::Solid,
        }
    }
}

/// Description of one field, for output and diagnostics.
#[derive(Clone, Copy, Debug)]
pub struct FieldInfo {
    pub name: &'static str,
    pub unit: &'static str,
    /// Written to per-particle output (VTK).
    pub output: bool,
}

macro_rules! particle_fields {
    (
        f64 { $( $(#[$fm:meta])* $fname:ident : $funit:literal, $fout:literal; )* }
        u32 { $( $(#[$im:meta])* $iname:ident : $iunit:literal, $iout:literal; )* }
    ) => {
        /// All particles, one `Vec` per field (struct of arrays).
        #[derive(Clone, Debug, Default, PartialEq)]
        pub struct Particles {
            $( $(#[$fm])* pub $fname: Vec<f64>, )*
            $( $(#[$im])* pub $iname: Vec<u32>, )*
        }

        /// The `f64` fields in declaration order.
        pub const F64_FIELDS: &[FieldInfo] = &[
            $( FieldInfo { name: stringify!($fname), unit: $funit, output: $fout }, )*
        ];
        /// The `u32` fields in declaration order.
        pub const U32_FIELDS: &[FieldInfo] = &[
            $( FieldInfo { name: stringify!($iname), unit: $iunit, output: $iout }, )*
        ];
        /// The number of `f64` and of `u32` fields: the field lists below are
        /// arrays, so that listing them (each re-sort, each multi-rate
        /// gathering) does not allocate.
        pub const N_F64: usize = F64_FIELDS.len();
        pub const N_U32: usize = U32_FIELDS.len();

        impl Particles {
            /// Number of particles.
            pub fn len(&self) -> usize { self.x.len() }
            pub fn is_empty(&self) -> bool { self.x.is_empty() }

            /// Append one particle with every field zero; returns its index.
            pub fn push_zeroed(&mut self) -> usize {
                $( self.$fname.push(0.0); )*
                $( self.$iname.push(0); )*
                self.x.len() - 1
            }

            /// The `f64` fields, in the order of [`F64_FIELDS`].
            pub fn f64_fields(&self) -> [&[f64]; N_F64] {
                [ $( &self.$fname[..], )* ]
            }
            /// The `u32` fields, in the order of [`U32_FIELDS`].
            pub fn u32_fields(&self) -> [&[u32]; N_U32] {
                [ $( &self.$iname[..], )* ]
            }
            pub fn f64_fields_mut(&mut self) -> [&mut Vec<f64>; N_F64] {
                [ $( &mut self.$fname, )* ]
            }
            pub fn u32_fields_mut(&mut self) -> [&mut Vec<u32>; N_U32] {
                [ $( &mut self.$iname, )* ]
            }
        }
    };
}

particle_fields! {
    f64 {
        /// Position x (m).
        x: "m", false;
        /// Position y (m).
        y: "m", false;
        /// Velocity x (m/s).
        u: "m/s", true;
        /// Velocity y (m/s).
        v: "m/s", true;
        /// Density ρ0 + Δt dρ/dt of the last step's final velocity (eq. 20): the
        /// compression left after the projection (kg/m^3).
        rho: "kg/m^3", true;
        /// Pressure (Pa); also the warm start of the next pressure solve.
        p: "Pa", true;
        /// Mass (kg per metre of depth, 2-D).
        mass: "kg/m", false;
        /// Smoothing length (m).
        h: "m", false;
        /// Reference density rho0 of the particle's material (kg/m^3).
        rho0: "kg/m^3", false;
        /// Dynamic viscosity (Pa s); walls carry the viscosity of the fluid they bound.
        mu: "Pa s", false;
        /// Initial position x (m), for displacement output.
        x0: "m", false;
        /// Initial position y (m).
        y0: "m", false;
        /// Wall particles: unit normal of the fluid-facing wall surface, x.
        wall_nx: "1", false;
        /// Wall particles: unit normal of the fluid-facing wall surface, y.
        wall_ny: "1", false;
        /// Wall particles: distance behind the wall surface (m), d_b of eq. 29.
        wall_depth: "m", false;
        /// Solids: deviatoric stress Sxx (Pa).
        sxx: "Pa", true;
        /// Solids: deviatoric stress Sxy (Pa).
        sxy: "Pa", true;
        /// Solids: deviatoric stress Syy (Pa).
        syy: "Pa", true;
        /// Solids: the mean stress −tr σ/3 (Pa), so σ = −ps I + S. It equals `p`
        /// except where a solid touches fluid: there `p` is the fluid pressure.
        ps: "Pa", true;
        /// Solids: shear modulus G (Pa).
        shear: "Pa", false;
        /// Solids: bulk modulus K of the equation of state P = K(ρ/ρ0 − 1) (Pa).
        bulk: "Pa", false;
    }
    u32 {
        /// Stable particle identity (unchanged by the sort).
        id: "1", true;
        /// [`Kind`] as u32.
        kind: "1", true;
        /// Index of the material in the case file.
        material: "1", true;
        /// Index of the block (fluid, wall or solid) the particle was created in; for solids, the body.
        block: "1", false;
        /// 1 for particles whose motion is prescribed (clamped solid regions).
        fixed: "1", true;
    }
}

impl Particles {
    pub fn kind_of(&self, i: usize) -> Kind {
        Kind::from_u32(self.kind[i])
    }

    pub fn is_fluid(&self, i: usize) -> bool {
        self.kind[i] == Kind::Fluid as u32
    }

    /// Fluid or a fluid buffer particle (inlet, outlet): what a fluid
    /// particle's viscous and density terms treat as fluid.
    pub fn is_liquid(&self, i: usize) -> bool {
        matches!(self.kind[i], 0 | 3 | 4)
    }

    /// An inlet or outlet buffer particle.
    pub fn is_buffer(&self, i: usize) -> bool {
        matches!(self.kind[i], 3 | 4)
    }

    pub fn is_solid(&self, i: usize) -> bool {
        self.kind[i] == Kind::Solid as u32
    }

    /// Sound speed of a solid particle's equation of state, (K/ρ0)^½ (m/s).
    pub fn solid_sound_speed(&self, i: usize) -> f64 {
        (self.bulk[i] / self.rho0[i]).sqrt()
    }

    /// Reorder every field: after the call, slot k holds the particle that was at `perm[k]`.
    pub fn permute(&mut self, perm: &[u32]) {
        self.permute_with(perm, &mut Vec::new(), &mut Vec::new());
    }

    /// [`permute`](Self::permute) through the caller's scratch buffers (each
    /// left holding one field's old values): kept across steps, a re-sort
    /// then allocates and frees nothing. (Freeing a buffer of the particles'
    /// size raises glibc's mmap threshold, and the heap then keeps later
    /// large allocations: measured +44 bytes per particle of peak at 10⁶ on
    /// 2 threads.)
    pub fn permute_with(&mut self, perm: &[u32], tmp_f: &mut Vec<f64>, tmp_u: &mut Vec<u32>) {
        assert_eq!(perm.len(), self.len(), "permutation length");
        for f in self.f64_fields_mut() {
            tmp_f.clear();
            tmp_f.extend(perm.iter().map(|&k| f[k as usize]));
            std::mem::swap(f, tmp_f);
        }
        for f in self.u32_fields_mut() {
            tmp_u.clear();
            tmp_u.extend(perm.iter().map(|&k| f[k as usize]));
            std::mem::swap(f, tmp_u);
        }
    }

    /// Sets `self` to the particles `idx` of `src`, in that order (its
    /// buffers reused): `src.clone()` then a `retain` of `idx`, without the
    /// copy of the others.
    pub fn select_from(&mut self, src: &Particles, idx: &[usize]) {
        for (dst, from) in self.f64_fields_mut().into_iter().zip(src.f64_fields()) {
            dst.clear();
            dst.extend(idx.iter().map(|&i| from[i]));
        }
        for (dst, from) in self.u32_fields_mut().into_iter().zip(src.u32_fields()) {
            dst.clear();
            dst.extend(idx.iter().map(|&i| from[i]));
        }
    }

    /// Keeps the particles with `keep[i]`, in their order.
    pub fn retain(&mut self, keep: &[bool]) {
        assert_eq!(keep.len(), self.len(), "mask length");
        for f in self.f64_fields_mut() {
            let mut k = keep.iter();
            f.retain(|_| *k.next().unwrap_or(&false));
        }
        for f in self.u32_fields_mut() {
            let mut k = keep.iter();
            f.retain(|_| *k.next().unwrap_or(&false));
        }
    }

    /// Count of particles of a kind.
    pub fn count(&self, kind: Kind) -> usize {
        self.kind.iter().filter(|&&k| k == kind as u32).count()
    }

    /// Total mass of the particles of a kind, summed in index order of the ids
    /// (so the value does not depend on the sort order).
    pub fn total_mass(&self, kind: Kind) -> f64 {
        let mut pairs: Vec<(u32, f64)> =
            (0..self.len()).filter(|&i| self.kind[i] == kind as u32).map(|i| (self.id[i], self.mass[i])).collect();
        pairs.sort_by_key(|&(id, _)| id);
        pairs.iter().map(|&(_, m)| m).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_tables_match_struct() {
        let p = Particles::default();
        assert_eq!(p.f64_fields().len(), F64_FIELDS.len());
        assert_eq!(p.u32_fields().len(), U32_FIELDS.len());
    }

    #[test]
    fn permute_moves_every_field() {
        let mut p = Particles::default();
        for i in 0..4 {
            let k = p.push_zeroed();
            p.x[k] = i as f64;
            p.wall_depth[k] = 10.0 * i as f64;
            p.id[k] = i;
        }
        p.permute(&[2, 0, 3, 1]);
        assert_eq!(p.x, vec![2.0, 0.0, 3.0, 1.0]);
        assert_eq!(p.wall_depth, vec![20.0, 0.0, 30.0, 10.0]);
        assert_eq!(p.id, vec![2, 0, 3, 1]);
    }
}
