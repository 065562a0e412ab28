//! The directional references (bent normals, SSDO, the AO-only baseline, layer 0's direct
//! light), checked against closed forms, and their cache, determinism and metrics.
//!
//! Tolerances: every estimate is a mean over N cosine-weighted rays, so it is compared with
//! the analytic value within 4 of the standard errors the reference reports for it (the
//! sample standard deviation over sqrt(N), as if the rays were independent; the stratified
//! rays scatter far less, so the checks are conservative). A reported standard error is
//! itself checked against an analytic upper bound, so that an inflated one cannot make a
//! check vacuous. Values that are exact (k_A = 1 on an open plane, a zero bounce) must be
//! exact up to f32 rounding.
#![cfg(feature = "reference")]

use glam::Vec3;
use layered_ao::camera::{Camera, DepthMode, Projection};
use layered_ao::raycast::RayCaster;
use layered_ao::reference::{
    ao_baseline, bent_normal_metrics, compute_directional_reference,
    compute_directional_reference_with_threads, compute_reference, ssdo_metrics, view_to_world_directions,
    CacheOutcome, DirectionalImage, DirectionalKey, DirectionalSettings, InvalidReason, Lighting,
    LightingField, MetricsError, ReferenceCache, ReferenceError,
};
use layered_ao::scene::builtin::builtin;
use layered_ao::scene::FlatMesh;
use std::f64::consts::PI;

mod cache;
mod cornell;
mod metrics;
mod outputs;
mod plane;
mod throughput;
mod wall;

// ---------------------------------------------------------------------------------------------
// Scene helpers (world up is +Y: the sky's gradient is defined by it)

type Tri = [Vec3; 3];

/// A mesh of separate triangles; `albedo` per triangle (empty: the default everywhere).
fn mesh_of(tris: &[Tri], albedo: &[Vec3]) -> FlatMesh {
    FlatMesh {
        positions: tris.iter().flatten().copied().collect(),
        normals: Vec::new(),
        indices: (0..3 * tris.len() as u32).collect(),
        albedo: albedo.iter().flat_map(|&a| [a; 3]).collect(),
    }
}

/// Two triangles a-b-c, a-c-d.
fn quad(a: Vec3, b: Vec3, c: Vec3, d: Vec3) -> [Tri; 2] {
    [[a, b, c], [a, c, d]]
}

fn perspective(fov_deg: f32, near: f32, far: f32) -> Projection {
    Projection::Perspective {
        fov_y_rad: fov_deg.to_radians(),
        near,
        far,
        depth: DepthMode::Reversed,
    }
}

fn directional(
    mesh: &FlatMesh,
    camera: &Camera,
    w: u32,
    h: u32,
    s: &DirectionalSettings,
) -> DirectionalImage {
    let caster = RayCaster::new(mesh);
    compute_directional_reference(mesh, &caster, camera, w, h, s).expect("valid settings")
}

fn settings(radius: f32, rays: u32) -> DirectionalSettings {
    DirectionalSettings {
        seed: 1,
        ..DirectionalSettings::new(radius, rays)
    }
}

fn rgb(v: Vec3) -> [f64; 3] {
    v.as_dvec3().to_array()
}
