//! Particles of a tank: fluid first, then the wall layer that carries pressure, then dummies.
//! Built from a scene on a square lattice of spacing l0 (fluid at (i+½)l0, (j+½)l0).

use crate::scene::{Scene, Wall};
use nalgebra::Vector2;

/// A 2D vector (position, velocity, force) [SI units].
pub type Vec2 = Vector2<f64>;

/// Struct of arrays. Indices `0..n_fluid` are fluid, `n_fluid..n_fluid+n_wall` the wall layer
/// (first wall row: carries a pressure unknown and the tank's loads), the rest dummies
/// (further wall rows: count in n and in the HS sum, no pressure unknown). Positions and velocities are in the frame of computation
/// (inertial or tank, see [`crate::scene::Frame`]).
#[derive(Debug, Clone)]
pub struct Particles {
    /// Positions [m].
    pub pos: Vec<Vec2>,
    /// Velocities [m/s].
    pub vel: Vec<Vec2>,
    /// Pressures [Pa] (0 for dummies).
    pub pressure: Vec<f64>,
    /// Fluid particles (the first indices).
    pub n_fluid: usize,
    /// Wall-layer particles (after the fluid).
    pub n_wall: usize,
    /// Wall and dummy positions in tank coordinates (index − n_fluid).
    pub rest: Vec<Vec2>,
    /// Inward unit normal (into the fluid) of each wall-layer particle, tank axes.
    pub wall_normal: Vec<Vec2>,
    /// Length of wall the particle represents (0 for corners).
    pub wall_segment: Vec<f64>,
    /// Which wall a wall-layer particle belongs to (None for corners).
    pub wall_of: Vec<Option<Wall>>,
}

impl Particles {
    /// All particles: fluid, wall layer and dummies.
    pub fn len(&self) -> usize {
        self.pos.len()
    }
    /// No particles at all.
    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }
    /// Particles that carry pressure (fluid and wall layer).
    pub fn n_pressure(&self) -> usize {
        self.n_fluid + self.n_wall
    }

    /// Lays out the particles of a validated scene, in tank coordinates.
    pub fn from_scene(scene: &Scene) -> Particles {
        let l0 = scene.l0;
        let nx = (scene.tank.length / l0).round() as i64;
        let ny = (scene.tank.height / l0).round() as i64;
        let nl = scene.wall_layers() as i64;
        let (w, h) = scene.fill_rect();
        let nfx = (w / l0 + 1e-9).floor() as i64;
        let nfy = (h / l0 + 1e-9).floor() as i64;
        let at = |i: i64, j: i64| Vec2::new((i as f64 + 0.5) * l0, (j as f64 + 0.5) * l0);

        let mut pos = Vec::with_capacity(scene.particle_counts().1);
        for j in 0..nfy {
            for i in 0..nfx {
                pos.push(at(i, j));
            }
        }
        let n_fluid = pos.len();

        let top = if scene.tank.closed { ny + nl } else { ny };
        let mut walls = Vec::new();
        let mut dummies = Vec::new();
        for j in -nl..top {
            for i in -nl..nx + nl {
                let inside = (0..nx).contains(&i) && (0..ny).contains(&j);
                if inside {
                    continue;
                }
                let dx = if i < 0 {
                    -i - 1
                } else if i >= nx {
                    i - nx
                } else {
                    0
                };
                let dy = if j < 0 {
                    -j - 1
                } else if j >= ny {
                    j - ny
                } else {
                    0
                };
                if dx.max(dy) == 0 {
                    let (normal, wall) = match (i < 0, i >= nx, j < 0, j >= ny) {
                        (true, false, false, false) => (Vec2::new(1.0, 0.0), Some(Wall::Left)),
                        (false, true, false, false) => (Vec2::new(-1.0, 0.0), Some(Wall::Right)),
                        (false, false, true, false) => (Vec2::new(0.0, 1.0), Some(Wall::Bottom)),
                        (false, false, false, true) => (Vec2::new(0.0, -1.0), Some(Wall::Roof)),
                        (l, r, b, t) => {
                            let nxn = if l {
                                1.0
                            } else if r {
                                -1.0
                            } else {
                                0.0
                            };
                            let nyn = if b {
                                1.0
                            } else if t {
                                -1.0
                            } else {
                                0.0
                            };
                            (Vec2::new(nxn, nyn).normalize(), None)
                        }
                    };
                    walls.push((at(i, j), normal, wall));
                } else {
                    dummies.push(at(i, j));
                }
            }
        }
        let n_wall = walls.len();
        let mut rest = Vec::with_capacity(n_wall + dummies.len());
        let mut wall_normal = Vec::with_capacity(n_wall);
        let mut wall_segment = Vec::with_capacity(n_wall);
        let mut wall_of = Vec::with_capacity(n_wall);
        for (p, nrm, wall) in walls {
            rest.push(p);
            wall_normal.push(nrm);
            wall_segment.push(if wall.is_some() { l0 } else { 0.0 });
            wall_of.push(wall);
        }
        rest.extend(dummies);
        pos.extend(rest.iter().copied());
        let n = pos.len();
        Particles {
            vel: vec![Vec2::zeros(); n],
            pressure: vec![0.0; n],
            pos,
            n_fluid,
            n_wall,
            rest,
            wall_normal,
            wall_segment,
            wall_of,
        }
    }
}
