//! Shared helpers: skeletons, random states, and an energy oracle independent of the crate (the model's
//! forward kinematics in dual numbers along q̇).
#![allow(dead_code, clippy::needless_range_loop)]

use acinonyx_model::{cheetah24, Skeleton};
use num_dual::Dual64;

pub const G: f64 = 9.81;

/// A deterministic pseudo-random number in [−1, 1).
pub fn rnd(seed: &mut u64) -> f64 {
    *seed = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    ((*seed >> 11) as f64 / (1u64 << 53) as f64) * 2.0 - 1.0
}

/// A random state of cheetah-24 (moderate angles, away from the θ = ±π/2 charts).
pub fn cheetah_state(sk: &Skeleton, seed: &mut u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let p = sk.n_coords();
    let q: Vec<f64> = (0..p)
        .map(|i| match i {
            0..=2 => rnd(seed),
            5 => 3.0 + 0.3 * rnd(seed),
            _ => 0.4 * rnd(seed),
        })
        .collect();
    let dq: Vec<f64> = (0..p).map(|_| 2.0 * rnd(seed)).collect();
    let ddq: Vec<f64> = (0..p).map(|_| 20.0 * rnd(seed)).collect();
    (q, dq, ddq)
}

pub fn cheetah() -> Skeleton {
    cheetah24("jules")
}

/// A planar two-link pendulum hanging from a massless anchor (hinges about y, gravity along −z).
pub fn pendulum_toml(m1: f64, m2: f64, l1: f64, c1: f64, c2: f64, i1: f64, i2: f64) -> String {
    format!(
        r#"name = "pendulum-2"
convention = "relative"

[[coordinates]]
name = "x"
sigma = 0
[[coordinates]]
name = "y"
sigma = 0
[[coordinates]]
name = "z"
sigma = 0
[[coordinates]]
name = "a1"
sigma = 1
[[coordinates]]
name = "a2"
sigma = 1

[[links]]
name = "anchor"
position = ["x", "y", "z"]
mass = 0.0
inertia = [0.0, 0.0, 0.0]

[[links]]
name = "upper"
parent = "anchor"
rotations = [{{ axis = "y", coordinate = "a1" }}]
mass = {m1}
com = [0.0, 0.0, {nc1}]
inertia = [0.01, {i1}, 0.02]

[[links]]
name = "lower"
parent = "upper"
origin = [0.0, 0.0, {nl1}]
rotations = [{{ axis = "y", coordinate = "a2" }}]
mass = {m2}
com = [0.0, 0.0, {nc2}]
inertia = [0.03, {i2}, 0.01]

[[markers]]
name = "tip"
link = "lower"
sigma_px = 1

[[feet]]
name = "tip_foot"
link = "lower"
offset = [0.0, 0.0, {nc2x2}]
"#,
        nc1 = -c1,
        nl1 = -l1,
        nc2 = -c2,
        nc2x2 = -2.0 * c2,
    )
}

/// A spatial chain of `axes.len()` links hanging from a massless anchor, with a motor per hinge.
pub fn chain_toml(axes: &[char]) -> String {
    let mut s = String::from("name = \"chain\"\nconvention = \"relative\"\n");
    for c in ["x", "y", "z"] {
        s += &format!("[[coordinates]]\nname = \"{c}\"\nsigma = 0\n");
    }
    for i in 0..axes.len() {
        s += &format!("[[coordinates]]\nname = \"a{i}\"\nsigma = 1\n");
    }
    s += "[[links]]\nname = \"anchor\"\nposition = [\"x\", \"y\", \"z\"]\nmass = 0.0\ninertia = [0.0, 0.0, 0.0]\n";
    for (i, a) in axes.iter().enumerate() {
        let parent = if i == 0 {
            "anchor".to_string()
        } else {
            format!("l{}", i - 1)
        };
        let origin = if i == 0 { 0.0 } else { -0.3 };
        s += &format!(
            "[[links]]\nname = \"l{i}\"\nparent = \"{parent}\"\norigin = [0.02, 0.0, {origin}]\n\
             rotations = [{{ axis = \"{a}\", coordinate = \"a{i}\" }}]\nmass = {m}\ncom = [0.01, 0.0, -0.15]\n\
             inertia = [{ix}, {iy}, 0.002]\n",
            m = 1.0 + 0.3 * i as f64,
            ix = 0.01 + 0.002 * i as f64,
            iy = 0.012,
        );
    }
    s += "[[markers]]\nname = \"tip\"\nlink = \"l0\"\nsigma_px = 1\n";
    for i in 1..axes.len() {
        s += &format!(
            "[[motors]]\nname = \"m{i}\"\nparent = \"l{}\"\nchild = \"l{i}\"\naxes = \"{}\"\n",
            i - 1,
            axes[i]
        );
    }
    s += "[[motors]]\nname = \"m0\"\nparent = \"anchor\"\nchild = \"l0\"\naxes = \"xyz\"\n";
    s
}

pub fn skeleton_from_toml(text: &str) -> Skeleton {
    let spec = toml::from_str(text).expect("test skeleton parses");
    Skeleton::from_spec(spec, "test").expect("test skeleton is valid")
}

/// COM velocity, world angular velocity and rotation of one link.
pub type LinkVelocity = ([f64; 3], [f64; 3], [[f64; 3]; 3]);

/// Per link: COM velocity and world angular velocity for (q, q̇), from the model's forward kinematics in
/// one dual number along q̇ (independent of the crate under test).
pub fn link_velocities(sk: &Skeleton, q: &[f64], dq: &[f64]) -> Vec<LinkVelocity> {
    let qd: Vec<Dual64> = q.iter().zip(dq).map(|(&a, &b)| Dual64::new(a, b)).collect();
    let f = sk.frames(&qd);
    sk.links
        .iter()
        .enumerate()
        .map(|(l, link)| {
            let r = &f.rotation[l];
            let c: Vec<Dual64> = (0..3)
                .map(|k| {
                    f.origin[l][k]
                        + r[k][0] * link.com[0]
                        + r[k][1] * link.com[1]
                        + r[k][2] * link.com[2]
                })
                .collect();
            let v = [c[0].eps, c[1].eps, c[2].eps];
            // ω̂ = Ṙ Rᵀ.
            let w_hat = |i: usize, j: usize| (0..3).map(|k| r[i][k].eps * r[j][k].re).sum::<f64>();
            let w = [
                0.5 * (w_hat(2, 1) - w_hat(1, 2)),
                0.5 * (w_hat(0, 2) - w_hat(2, 0)),
                0.5 * (w_hat(1, 0) - w_hat(0, 1)),
            ];
            let r0 = std::array::from_fn(|i| std::array::from_fn(|j| r[i][j].re));
            (v, w, r0)
        })
        .collect()
}

/// E_k = ½ Σ m v² + ½ ω_bᵀ I ω_b with ω_b = Rᵀ ω.
pub fn kinetic(sk: &Skeleton, q: &[f64], dq: &[f64]) -> f64 {
    link_velocities(sk, q, dq)
        .iter()
        .zip(&sk.links)
        .map(|((v, w, r), link)| {
            let m = link.mass.unwrap();
            let i = link.inertia.unwrap();
            let wb: Vec<f64> = (0..3)
                .map(|k| r[0][k] * w[0] + r[1][k] * w[1] + r[2][k] * w[2])
                .collect();
            0.5 * m * (v[0] * v[0] + v[1] * v[1] + v[2] * v[2])
                + 0.5 * (i[0] * wb[0] * wb[0] + i[1] * wb[1] * wb[1] + i[2] * wb[2] * wb[2])
        })
        .sum()
}

/// E_p = Σ m g z_COM.
pub fn potential(sk: &Skeleton, q: &[f64]) -> f64 {
    let f = sk.frames(q);
    sk.links
        .iter()
        .enumerate()
        .map(|(l, link)| {
            let r = &f.rotation[l];
            let z = f.origin[l][2]
                + r[2][0] * link.com[0]
                + r[2][1] * link.com[1]
                + r[2][2] * link.com[2];
            link.mass.unwrap() * G * z
        })
        .sum()
}

/// M, C, G from the energies by finite differences: M by polarisation of the quadratic form E_k(q, ·),
/// C = Ṁ q̇ − ∂E_k/∂q, G = ∂E_p/∂q (central differences).
pub fn lagrangian_mcg(sk: &Skeleton, q: &[f64], dq: &[f64]) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let p = q.len();
    let mass = |q: &[f64]| -> Vec<f64> {
        let e = |i: usize, j: usize| {
            let mut v = vec![0.0; p];
            v[i] += 1.0;
            v[j] += 1.0;
            kinetic(sk, q, &v)
        };
        let diag: Vec<f64> = (0..p)
            .map(|i| {
                kinetic(sk, q, &{
                    let mut v = vec![0.0; p];
                    v[i] = 1.0;
                    v
                })
            })
            .collect();
        let mut m = vec![0.0; p * p];
        for i in 0..p {
            for j in 0..p {
                m[i * p + j] = if i == j {
                    2.0 * diag[i]
                } else {
                    e(i, j) - diag[i] - diag[j]
                };
            }
        }
        m
    };
    let m = mass(q);
    let h = 1e-6;
    let shift = |s: f64| -> Vec<f64> { q.iter().zip(dq).map(|(a, b)| a + s * b).collect() };
    let (mp, mm) = (mass(&shift(h)), mass(&shift(-h)));
    let mut c = vec![0.0; p];
    let mut g = vec![0.0; p];
    for i in 0..p {
        let mdot_dq: f64 = (0..p)
            .map(|j| (mp[i * p + j] - mm[i * p + j]) / (2.0 * h) * dq[j])
            .sum();
        let (mut a, mut b) = (q.to_vec(), q.to_vec());
        a[i] += h;
        b[i] -= h;
        let dek = (kinetic(sk, &a, dq) - kinetic(sk, &b, dq)) / (2.0 * h);
        c[i] = mdot_dq - dek;
        g[i] = (potential(sk, &a) - potential(sk, &b)) / (2.0 * h);
    }
    (m, c, g)
}

/// max |a − b| / (1 + max |b|).
pub fn rel_err(a: &[f64], b: &[f64]) -> f64 {
    let scale = 1.0 + b.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    a.iter()
        .zip(b)
        .fold(0.0f64, |m, (x, y)| m.max((x - y).abs()))
        / scale
}
