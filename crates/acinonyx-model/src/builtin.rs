//! Built-in skeletons: AcinoSet's 20-marker / 25-coordinate cheetah and the monocular paper's
//! 24-marker / 28-coordinate cheetah with per-animal link parameters.
//!
//! Both are ordinary [`SkeletonSpec`]s built in code, so `acinonyx skeleton show NAME` can write them out
//! as a file that users edit for their own animals.

use crate::spec::*;
use std::f64::consts::PI;

fn coord(name: &str, sigma: f64, lo: Option<f64>, hi: Option<f64>) -> CoordinateSpec {
    CoordinateSpec {
        name: name.into(),
        sigma,
        lower: lo,
        upper: hi,
    }
}
fn sym(name: &str, sigma: f64, b: f64) -> CoordinateSpec {
    coord(name, sigma, Some(-b), Some(b))
}
fn r(axis: Axis, c: &str) -> RotationSpec {
    RotationSpec {
        axis,
        coordinate: c.into(),
    }
}
fn link(name: &str, parent: Option<&str>, origin: [f64; 3]) -> LinkSpec {
    LinkSpec {
        name: name.into(),
        parent: parent.map(Into::into),
        origin,
        position: None,
        rotations: vec![],
        joint: None,
        mass: None,
        com: [0.0; 3],
        inertia: None,
        angle_sigma: None,
    }
}
fn marker(name: &str, link: &str, offset: [f64; 3], sigma_px: f64) -> MarkerSpec {
    MarkerSpec {
        name: name.into(),
        link: link.into(),
        offset,
        sigma_px,
    }
}

/// AcinoSet's kinematic cheetah (fte-reference.md §2): 14 links, 20 markers, 25 coordinates with the
/// reference model σ and joint limits; measurement σ R = 5 px for every marker.
pub fn acinoset() -> Skeleton {
    use Axis::*;
    let (p6, p2, t3) = (PI / 6.0, PI / 2.0, 2.0 * PI / 3.0);
    let coordinates = vec![
        coord("x_0", 4.0, None, None),
        coord("y_0", 7.0, None, None),
        coord("z_0", 5.0, None, None),
        sym("phi_0", 13.0, p6),
        sym("theta_0", 9.0, p6),
        coord("psi_0", 26.0, None, None),
        sym("phi_1", 32.0, p6),
        sym("theta_1", 18.0, p6),
        sym("psi_1", 12.0, p6),
        sym("theta_2", 43.0, p6),
        sym("phi_3", 10.0, p6),
        sym("theta_3", 53.0, p6),
        sym("psi_3", 34.0, p6),
        sym("theta_4", 90.0, t3),
        sym("psi_4", 43.0, t3),
        sym("theta_5", 118.0, t3),
        sym("psi_5", 51.0, t3),
        sym("theta_6", 247.0, p2),
        coord("theta_7", 186.0, Some(-PI), Some(0.0)),
        sym("theta_8", 194.0, p2),
        coord("theta_9", 164.0, Some(-PI), Some(0.0)),
        sym("theta_10", 295.0, p2),
        coord("theta_11", 243.0, Some(0.0), Some(PI)),
        sym("theta_12", 334.0, p2),
        coord("theta_13", 149.0, Some(0.0), Some(PI)),
    ];
    let mut head = link("head", None, [0.0; 3]);
    head.position = Some(["x_0".into(), "y_0".into(), "z_0".into()]);
    head.rotations = vec![r(Y, "theta_0"), r(X, "phi_0"), r(Z, "psi_0")];
    let mut neck = link("neck", Some("head"), [0.0; 3]);
    neck.rotations = vec![r(Y, "theta_1"), r(X, "phi_1"), r(Z, "psi_1")];
    let mut front = link("front_torso", Some("neck"), [-0.28, 0.0, 0.0]);
    front.rotations = vec![r(Y, "theta_2")];
    let mut back = link("back_torso", Some("front_torso"), [-0.37, 0.0, 0.0]);
    back.rotations = vec![r(Y, "theta_3"), r(X, "phi_3"), r(Z, "psi_3")];
    let mut tail0 = link("tail_base", Some("back_torso"), [-0.37, 0.0, 0.0]);
    tail0.rotations = vec![r(Y, "theta_4"), r(Z, "psi_4")];
    let mut tail1 = link("tail_mid", Some("tail_base"), [-0.28, 0.0, 0.0]);
    tail1.rotations = vec![r(Y, "theta_5"), r(Z, "psi_5")];
    let hinge = |name: &str, parent: &str, origin: [f64; 3], c: &str| {
        let mut l = link(name, Some(parent), origin);
        l.rotations = vec![r(Y, c)];
        l
    };
    // Hip origin: tail_base + RI_3ᵀ(0.12, ±0.08, −0.06), tail_base = back torso origin + RI_3ᵀ(−0.37, 0, 0).
    let hip_x = -0.37 + 0.12;
    let links = vec![
        head,
        neck,
        front,
        back,
        tail0,
        tail1,
        hinge("l_shoulder", "front_torso", [-0.04, 0.08, -0.10], "theta_6"),
        hinge("l_front_knee", "l_shoulder", [0.0, 0.0, -0.24], "theta_7"),
        hinge(
            "r_shoulder",
            "front_torso",
            [-0.04, -0.08, -0.10],
            "theta_8",
        ),
        hinge("r_front_knee", "r_shoulder", [0.0, 0.0, -0.24], "theta_9"),
        hinge("l_hip", "back_torso", [hip_x, 0.08, -0.06], "theta_10"),
        hinge("l_back_knee", "l_hip", [0.0, 0.0, -0.32], "theta_11"),
        hinge("r_hip", "back_torso", [hip_x, -0.08, -0.06], "theta_12"),
        hinge("r_back_knee", "r_hip", [0.0, 0.0, -0.32], "theta_13"),
    ];
    let s = 5.0;
    let markers = vec![
        marker("nose", "head", [0.055, 0.0, -0.055], s),
        marker("r_eye", "head", [0.0, -0.03, 0.0], s),
        marker("l_eye", "head", [0.0, 0.03, 0.0], s),
        marker("neck_base", "neck", [-0.28, 0.0, 0.0], s),
        marker("spine", "front_torso", [-0.37, 0.0, 0.0], s),
        marker("tail_base", "back_torso", [-0.37, 0.0, 0.0], s),
        marker("tail1", "tail_base", [-0.28, 0.0, 0.0], s),
        marker("tail2", "tail_mid", [-0.36, 0.0, 0.0], s),
        marker("r_shoulder", "r_shoulder", [0.0; 3], s),
        marker("r_front_knee", "r_shoulder", [0.0, 0.0, -0.24], s),
        marker("r_front_ankle", "r_front_knee", [0.0, 0.0, -0.28], s),
        marker("l_shoulder", "l_shoulder", [0.0; 3], s),
        marker("l_front_knee", "l_shoulder", [0.0, 0.0, -0.24], s),
        marker("l_front_ankle", "l_front_knee", [0.0, 0.0, -0.28], s),
        marker("r_hip", "r_hip", [0.0; 3], s),
        marker("r_back_knee", "r_hip", [0.0, 0.0, -0.32], s),
        marker("r_back_ankle", "r_back_knee", [0.0, 0.0, -0.25], s),
        marker("l_hip", "l_hip", [0.0; 3], s),
        marker("l_back_knee", "l_hip", [0.0, 0.0, -0.32], s),
        marker("l_back_ankle", "l_back_knee", [0.0, 0.0, -0.25], s),
    ];
    let spec = SkeletonSpec {
        name: "acinoset".into(),
        description:
            "AcinoSet (Joska et al. 2021) kinematic cheetah: 20 markers, 25 coordinates, passive \
                      Rz·Rx·Ry chains (active y-x-z intrinsic)"
                .into(),
        convention: Convention::Relative,
        coordinates,
        links,
        markers,
        motors: vec![],
        feet: vec![],
    };
    Skeleton::from_spec(spec, "built-in acinoset").expect("built-in skeleton is valid")
}

/// Mass (kg), length (m), radius (m) of one link.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinkParams {
    /// Mass.
    pub mass: f64,
    /// Length.
    pub length: f64,
    /// Radius.
    pub radius: f64,
}

/// Per-animal link parameters of the 24-marker cheetah (monocular-reference.md §3).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CheetahParams {
    /// Rear torso (`base`, body_B).
    pub base: LinkParams,
    /// Front torso.
    pub body_f: LinkParams,
    /// Neck.
    pub neck: LinkParams,
    /// First tail segment.
    pub tail0: LinkParams,
    /// Second tail segment.
    pub tail1: LinkParams,
    /// Front thigh, calf, hock.
    pub front: [LinkParams; 3],
    /// Hind thigh, calf, hock.
    pub back: [LinkParams; 3],
}

const fn lp(mass: f64, length: f64, radius: f64) -> LinkParams {
    LinkParams {
        mass,
        length,
        radius,
    }
}

const R_B1: f64 = 0.09453803619658582;
const R_F1: f64 = 0.11411409419688896;
const R_B2: f64 = 0.08594366926962349;
const R_F2: f64 = 0.10711127670084557;

/// The animals with parameter sets: `jules`, `phantom`, `acinoset` (any other AcinoSet animal),
/// `shiraz`, `arabia` (force-plate trials).
pub const CHEETAH_ANIMALS: [&str; 5] = ["jules", "phantom", "acinoset", "shiraz", "arabia"];

/// Parameter set of an animal (AcinoSet animals other than jules and phantom use `acinoset`).
pub fn cheetah_params(animal: &str) -> CheetahParams {
    let leg_t = 0.012;
    match animal.to_ascii_lowercase().as_str() {
        "jules" => CheetahParams {
            base: lp(21.0, 0.296, R_B1),
            body_f: lp(14.0, 0.444, R_F1),
            neck: lp(0.4, 0.35, 0.1),
            tail0: lp(0.4, 0.28, 0.0255),
            tail1: lp(0.2, 0.36, 0.0255),
            front: [
                lp(0.2052, 0.24, leg_t),
                lp(0.0816, 0.28, 0.005),
                lp(0.02, 0.155, 0.008),
            ],
            back: [
                lp(0.252, 0.27, leg_t),
                lp(0.12, 0.33, 0.01),
                lp(0.072, 0.245, 0.01),
            ],
        },
        "phantom" => CheetahParams {
            base: lp(18.6, 0.296, R_B1),
            body_f: lp(12.4, 0.444, R_F1),
            neck: lp(0.4, 0.31, 0.1),
            tail0: lp(0.4, 0.28, 0.0255),
            tail1: lp(0.2, 0.36, 0.0255),
            front: [
                lp(0.2052, 0.26, leg_t),
                lp(0.0816, 0.27, 0.005),
                lp(0.02, 0.125, 0.008),
            ],
            back: [
                lp(0.252, 0.26, leg_t),
                lp(0.12, 0.29, 0.01),
                lp(0.072, 0.265, 0.01),
            ],
        },
        "shiraz" | "arabia" => {
            let arabia = animal.eq_ignore_ascii_case("arabia");
            CheetahParams {
                base: lp(if arabia { 18.0 } else { 19.0 }, 0.252, R_B2),
                body_f: lp(if arabia { 9.0 } else { 13.0 }, 0.378, R_F2),
                neck: lp(0.4, 0.308, 0.1),
                tail0: lp(0.4, 0.3, 0.0255),
                tail1: lp(0.2, 0.3, 0.0255),
                front: [
                    lp(0.162, 0.242, leg_t),
                    lp(0.067, 0.232, 0.008),
                    lp(0.02, if arabia { 0.1 } else { 0.12 }, 0.008),
                ],
                back: [
                    lp(0.189, 0.267, leg_t),
                    lp(0.156, 0.278, 0.01),
                    lp(0.06, 0.17, 0.01),
                ],
            }
        }
        _ => CheetahParams {
            base: lp(28.0, 0.37, R_B1),
            body_f: lp(14.0, 0.37, R_F1),
            neck: lp(0.4, 0.308, 0.1),
            tail0: lp(0.4, 0.28, 0.0255),
            tail1: lp(0.2, 0.36, 0.0255),
            front: [
                lp(0.2052, 0.24, leg_t),
                lp(0.0816, 0.28, 0.005),
                lp(0.02, 0.14, 0.008),
            ],
            back: [
                lp(0.252, 0.32, leg_t),
                lp(0.12, 0.25, 0.01),
                lp(0.072, 0.22, 0.01),
            ],
        },
    }
}

/// A leg: thigh, calf and hock names, parent body, thigh origin in the parent frame, link parameters,
/// and the (signed) coordinates of its three hinges.
type LegSpec<'a> = (
    &'a str,
    &'a str,
    &'a str,
    &'a str,
    [f64; 3],
    [LinkParams; 3],
    [&'a str; 3],
);

/// Names of the 28 reduced coordinates of the 24-marker cheetah (columns of `dataset_full_pose.csv`).
pub const CHEETAH24_COORDS: [&str; 28] = [
    "base_x",
    "base_y",
    "base_z",
    "base_phi",
    "base_theta",
    "base_psi",
    "bodyF_phi",
    "bodyF_theta",
    "bodyF_psi",
    "neck_phi",
    "neck_theta",
    "neck_psi",
    "tail0_theta",
    "tail0_psi",
    "tail1_theta",
    "tail1_psi",
    "ufl_theta",
    "lfl_theta",
    "hfl_theta",
    "ufr_theta",
    "lfr_theta",
    "hfr_theta",
    "ubl_theta",
    "lbl_theta",
    "ubr_theta",
    "lbr_theta",
    "hbl_theta",
    "hbr_theta",
];

/// The monocular paper's 24-marker cheetah (monocular-reference.md §1–4) with the link parameters of
/// `animal`. Coordinates are the 28 reduced coordinates: the paper's Euler differences for base, spine,
/// neck and tail (the tail roll follows from its joint constraint) and the hinge angle of each leg joint
/// (hinge-y, with the paper's names and signs; see the comment at the legs). Marker σ is the paper's 2·σ_l.
pub fn cheetah24(animal: &str) -> Skeleton {
    let p = cheetah_params(animal);
    let (p6, t3, h) = (PI / 6.0, 2.0 * PI / 3.0, 3.0 * PI / 4.0);
    // Model σ of the 28 reduced coordinates: the paper's σ of the corresponding absolute angle.
    let s = [
        4.0, 7.0, 5.0, 13.0, 9.0, 26.0, 10.0, 53.0, 34.0, 32.0, 18.0, 12.0, 90.0, 43.0, 118.0,
        51.0, 247.0, 186.0, 91.0, 194.0, 164.0, 91.0, 295.0, 243.0, 334.0, 149.0, 132.0, 132.0,
    ];
    let n = &CHEETAH24_COORDS;
    let mut coordinates: Vec<CoordinateSpec> =
        (0..28).map(|i| coord(n[i], s[i], None, None)).collect();
    let mut lim = |i: usize, lo: f64, hi: f64| {
        coordinates[i].lower = Some(lo);
        coordinates[i].upper = Some(hi);
    };
    lim(3, -p6, p6); // base roll
    for i in 6..12 {
        lim(i, -p6, p6); // spine and neck
    }
    for i in 12..16 {
        lim(i, -t3, t3); // tail
    }
    for i in [16, 19, 22, 24] {
        lim(i, -h, h); // hip pitch
    }
    for i in [17, 20] {
        lim(i, -PI, 0.0); // fore knee
    }
    for i in [23, 25] {
        lim(i, 0.0, PI); // hind knee
    }
    for i in [18, 21] {
        lim(i, -PI / 4.0, h); // fore ankle
    }
    for i in [26, 27] {
        lim(i, -h, 0.0); // hind ankle
    }
    let ej = |kind, phi: Option<&str>, theta: Option<&str>, psi: Option<&str>| EulerJointSpec {
        kind,
        phi: phi.map(Into::into),
        theta: theta.map(Into::into),
        psi: psi.map(Into::into),
    };
    // Cylinder inertia about the COM: axial m r²/2, transverse m r²/4 + m L²/12.
    let body = |name: &str,
                parent: Option<&str>,
                origin: [f64; 3],
                joint: EulerJointSpec,
                q: LinkParams,
                com: [f64; 3],
                axial: usize| {
        let mut l = link(name, parent, origin);
        l.joint = Some(joint);
        l.mass = Some(q.mass);
        l.com = com;
        let t = q.mass * q.radius * q.radius / 4.0 + q.mass * q.length * q.length / 12.0;
        let mut inertia = [t; 3];
        inertia[axial] = q.mass * q.radius * q.radius / 2.0;
        l.inertia = Some(inertia);
        l
    };
    use EulerJointKind::*;
    let (lb, lf, ln) = (p.base.length, p.body_f.length, p.neck.length);
    let mut base = body(
        "base",
        None,
        [0.0; 3],
        ej(Root, Some("base_phi"), Some("base_theta"), Some("base_psi")),
        p.base,
        [0.0; 3],
        0,
    );
    base.position = Some(["base_x".into(), "base_y".into(), "base_z".into()]);
    let mut links = vec![
        base,
        body(
            "bodyF",
            Some("base"),
            [-lb / 2.0, 0.0, 0.0],
            ej(
                Free,
                Some("bodyF_phi"),
                Some("bodyF_theta"),
                Some("bodyF_psi"),
            ),
            p.body_f,
            [-lf / 2.0, 0.0, 0.0],
            0,
        ),
        body(
            "neck",
            Some("bodyF"),
            [-lf, 0.0, 0.0],
            ej(Free, Some("neck_phi"), Some("neck_theta"), Some("neck_psi")),
            p.neck,
            [-ln / 2.0, 0.0, 0.0],
            0,
        ),
        body(
            "tail0",
            Some("base"),
            [lb / 2.0, 0.0, 0.0],
            ej(HookeYz, None, Some("-tail0_theta"), Some("-tail0_psi")),
            p.tail0,
            [p.tail0.length / 2.0, 0.0, 0.0],
            0,
        ),
        body(
            "tail1",
            Some("tail0"),
            [p.tail0.length, 0.0, 0.0],
            ej(HookeYz, None, Some("-tail1_theta"), Some("-tail1_psi")),
            p.tail1,
            [p.tail1.length / 2.0, 0.0, 0.0],
            0,
        ),
    ];
    // Legs: (thigh, calf, hock) names, parent body, thigh origin in the parent frame, parameters, coordinates.
    let legs: [LegSpec; 4] = [
        (
            "UFL",
            "LFL",
            "HFL",
            "bodyF",
            [-lf, -p.body_f.radius, 0.0],
            p.front,
            ["-ufl_theta", "-lfl_theta", "-hfl_theta"],
        ),
        (
            "UFR",
            "LFR",
            "HFR",
            "bodyF",
            [-lf, p.body_f.radius, 0.0],
            p.front,
            ["-ufr_theta", "-lfr_theta", "-hfr_theta"],
        ),
        (
            "UBL",
            "LBL",
            "HBL",
            "base",
            [lb / 2.0, -p.base.radius, 0.0],
            p.back,
            ["-ubl_theta", "-lbl_theta", "-hbl_theta"],
        ),
        (
            "UBR",
            "LBR",
            "HBR",
            "base",
            [lb / 2.0, p.base.radius, 0.0],
            p.back,
            ["-ubr_theta", "-lbr_theta", "-hbr_theta"],
        ),
    ];
    // Paper link order (the order of its 54 absolute coordinates): UFL LFL HFL UFR LFR HFR UBL LBL UBR LBR HBL HBR.
    //
    // The legs' joints are hinge-y: the coordinate is the hinge angle (ufl_theta = −α for
    // R_UFL = R_bodyF·Ry(α)), not the paper's Euler difference bodyF_θ − UFL_θ with φ, ψ solved from the
    // revolute constraint (revolute-y). That difference does not determine the pose: for a given pitch
    // two hinge angles satisfy the constraint, both with the same y axis, so every link below is the
    // same too and x alone cannot tell them apart. With revolute-y (the branch whose hinge angle is
    // nearest the Euler difference) FK(28) missed FK(54) of the paper's reference files by up to 0.33 m
    // in 147 of their 664 frames (99 of the 498 of gt_multiview, paper_default and paper_data_driven,
    // up to 0.26 m), the wrong branch in 135 of 7968 leg-link frames, wherever a leg link is near
    // horizontal with its hinge axis tilted (there the paper's optimiser, free in all 54 angles, had let
    // the link's roll and yaw wander, e.g. φ = 2.84, θ = −1.72). With hinge-y, FK(28) of
    // `coords_from_absolute(q)` is within 2.2e-6 m of FK(54) in every frame (1e-6 m in all but one,
    // where the paper's q itself leaves the hinge plane by 2.8e-5 rad). The leg coordinates equal the
    // paper's Euler differences where the hinge axis is horizontal (median difference 4e-3 rad over the
    // reference frames; a rolled body makes them differ more).
    let leg_links = |(u, l, hk, parent, origin, q, c): LegSpec| {
        [
            body(
                u,
                Some(parent),
                origin,
                ej(HingeY, None, Some(c[0]), None),
                q[0],
                [0.0, 0.0, -q[0].length / 2.0],
                2,
            ),
            body(
                l,
                Some(u),
                [0.0, 0.0, -q[0].length],
                ej(HingeY, None, Some(c[1]), None),
                q[1],
                [0.0, 0.0, -q[1].length / 2.0],
                2,
            ),
            body(
                hk,
                Some(l),
                [0.0, 0.0, -q[1].length],
                ej(HingeY, None, Some(c[2]), None),
                q[2],
                [0.0, 0.0, -q[2].length / 2.0],
                2,
            ),
        ]
    };
    let [fl, fr, bl, br] = legs.map(leg_links);
    let [ubl, lbl, hbl] = bl;
    let [ubr, lbr, hbr] = br;
    links.extend(fl);
    links.extend(fr);
    links.extend([ubl, lbl, ubr, lbr, hbl, hbr]);
    // The paper's constant-acceleration σ of the absolute angles (process_sigma_Q_54), in link order.
    let angle_sigma: [[f64; 3]; 17] = [
        [13.0, 9.0, 26.0],
        [10.0, 53.0, 34.0],
        [32.0, 18.0, 12.0],
        [0.0, 90.0, 43.0],
        [0.0, 118.0, 51.0],
        [0.0, 247.0, 0.0],
        [0.0, 186.0, 0.0],
        [0.0, 91.0, 0.0],
        [0.0, 194.0, 0.0],
        [0.0, 164.0, 0.0],
        [0.0, 91.0, 0.0],
        [0.0, 295.0, 0.0],
        [0.0, 243.0, 0.0],
        [0.0, 334.0, 0.0],
        [0.0, 149.0, 0.0],
        [0.0, 132.0, 0.0],
        [0.0, 132.0, 0.0],
    ];
    for (l, s) in links.iter_mut().zip(angle_sigma) {
        l.angle_sigma = Some(s);
    }
    let sig = [
        1.20, 1.24, 1.18, 2.08, 2.04, 2.52, 2.73, 1.83, 3.47, 2.75, 2.69, 2.24, 3.40, 2.91, 2.85,
        2.27, 3.26, 2.76, 2.33, 2.40, 3.53, 2.69, 2.49, 2.34,
    ];
    let (lh_f, lh_b) = (p.front[2].length, p.back[2].length);
    let m = |i: usize, name: &str, link: &str, offset: [f64; 3]| {
        marker(name, link, offset, 2.0 * sig[i])
    };
    let markers = vec![
        m(0, "nose", "neck", [-ln - 0.055, 0.0, -0.055]),
        m(1, "r_eye", "neck", [-ln, 0.045, 0.0]),
        m(2, "l_eye", "neck", [-ln, -0.045, 0.0]),
        m(3, "neck_base", "neck", [0.0; 3]),
        m(4, "spine", "bodyF", [0.0; 3]),
        m(5, "tail_base", "tail0", [0.0; 3]),
        m(6, "tail1", "tail1", [0.0; 3]),
        m(7, "tail2", "tail1", [p.tail1.length, 0.0, 0.0]),
        m(8, "r_shoulder", "bodyF", [-lf + 0.06, 0.075, -0.15]),
        m(9, "r_front_knee", "LFR", [0.0; 3]),
        m(10, "r_front_ankle", "HFR", [0.0; 3]),
        m(11, "r_front_paw", "HFR", [0.0, 0.0, -lh_f]),
        m(12, "l_shoulder", "bodyF", [-lf + 0.06, -0.075, -0.15]),
        m(13, "l_front_knee", "LFL", [0.0; 3]),
        m(14, "l_front_ankle", "HFL", [0.0; 3]),
        m(15, "l_front_paw", "HFL", [0.0, 0.0, -lh_f]),
        m(16, "r_hip", "base", [lb / 2.0 - 0.06, 0.06, -0.1]),
        m(17, "r_back_knee", "LBR", [0.0; 3]),
        m(18, "r_back_ankle", "HBR", [0.0; 3]),
        m(19, "r_back_paw", "HBR", [0.0, 0.0, -lh_b]),
        m(20, "l_hip", "base", [lb / 2.0 - 0.06, -0.06, -0.1]),
        m(21, "l_back_knee", "LBL", [0.0; 3]),
        m(22, "l_back_ankle", "HBL", [0.0; 3]),
        m(23, "l_back_paw", "HBL", [0.0, 0.0, -lh_b]),
    ];
    links.shrink_to_fit();
    // The paper's 22 torque DOF (motors_22 of cheetah_model.json): the first link's axes, +τ on it, −τ on
    // the second.
    let motor = |name: &str, parent: &str, child: &str, axes: &str| MotorSpec {
        name: name.into(),
        parent: parent.into(),
        child: child.into(),
        axes: axes.into(),
    };
    let motors = vec![
        motor("neck_bodyF_torque", "neck", "bodyF", "xyz"),
        motor("bodyF_base_torque", "bodyF", "base", "xyz"),
        motor("base_tail0_torque", "base", "tail0", "yz"),
        motor("tail0_tail1_torque", "tail0", "tail1", "yz"),
        motor("front-left-hip-pitch", "bodyF", "UFL", "y"),
        motor("front-right-hip-pitch", "bodyF", "UFR", "y"),
        motor("back-left-hip-pitch", "base", "UBL", "y"),
        motor("back-right-hip-pitch", "base", "UBR", "y"),
        motor("UFL_LFL_torque", "UFL", "LFL", "y"),
        motor("UFR_LFR_torque", "UFR", "LFR", "y"),
        motor("UBL_LBL_torque", "UBL", "LBL", "y"),
        motor("UBR_LBR_torque", "UBR", "LBR", "y"),
        motor("LFL_HFL_torque", "LFL", "HFL", "y"),
        motor("LFR_HFR_torque", "LFR", "HFR", "y"),
        motor("LBL_HBL_torque", "LBL", "HBL", "y"),
        motor("LBR_HBR_torque", "LBR", "HBR", "y"),
    ];
    // Contact points: the hock bottoms.
    let foot = |link: &str, l: f64| FootSpec {
        name: format!("{link}_foot"),
        link: link.into(),
        offset: [0.0, 0.0, -l],
    };
    let feet = vec![
        foot("HFL", lh_f),
        foot("HFR", lh_f),
        foot("HBL", lh_b),
        foot("HBR", lh_b),
    ];
    let spec = SkeletonSpec {
        name: "cheetah-24".into(),
        description: format!(
            "Monocular-paper cheetah (da Silva et al.): 17 links, 24 markers, 28 reduced coordinates \
             (differences of absolute z-y-x Euler angles, hinge angles for the legs); link parameters of '{animal}'"
        ),
        convention: Convention::EulerDifference,
        coordinates,
        links,
        markers,
        motors,
        feet,
    };
    Skeleton::from_spec(spec, "built-in cheetah-24").expect("built-in skeleton is valid")
}

/// cheetah-24's coordinates of a pose given in the monocular paper's 28 reduced coordinates (its
/// `dataset_full_pose.csv`, the `x` of its result files): base, spine, neck and tail are the same; each
/// leg's Euler differences are read as the paper's revolute constraint reads them (φ, ψ solved, of the two
/// branches the one whose hinge angle is nearest the Euler difference) and given as hinge angles.
/// Over the paper's training set the leg coordinates change by a median 3.5e-3 rad (p90 0.12 rad).
pub fn cheetah24_from_paper_coords(x: &[f64; 28]) -> [f64; 28] {
    use std::sync::OnceLock;
    static SK: OnceLock<(Skeleton, Skeleton)> = OnceLock::new();
    let (paper, hinge) = SK.get_or_init(|| {
        let hinge = cheetah24("acinoset");
        let text = hinge
            .to_toml()
            .replace("kind = \"hinge-y\"", "kind = \"revolute-y\"");
        let spec: SkeletonSpec = toml::from_str(&text).expect("built-in skeleton serialises");
        let paper = Skeleton::from_spec(spec, "built-in cheetah-24 (paper's legs)")
            .expect("built-in skeleton is valid");
        (paper, hinge)
    });
    let mut q = vec![x[0], x[1], x[2]];
    for e in paper.absolute_euler(x) {
        q.extend(e);
    }
    let c = hinge
        .coords_from_absolute(&q)
        .expect("euler-difference skeleton");
    let mut out = *x;
    out.copy_from_slice(&c);
    out
}

/// Names accepted by [`builtin`].
pub const BUILTIN_NAMES: [&str; 2] = ["acinoset", "cheetah-24"];

/// A built-in skeleton by name; `animal` selects the cheetah-24 link parameters.
pub fn builtin(name: &str, animal: Option<&str>) -> Option<Skeleton> {
    match name {
        "acinoset" => Some(acinoset()),
        "cheetah-24" | "cheetah24" => Some(cheetah24(animal.unwrap_or("acinoset"))),
        _ => None,
    }
}

/// Checks that `animal` is one the skeleton `skeleton` knows: for `cheetah-24` (whose link parameters the
/// animal selects) one of [`CHEETAH_ANIMALS`], in any case; other skeletons take no animal parameters and
/// accept any name. The error says what is known.
pub fn check_animal(skeleton: &str, animal: &str) -> Result<(), String> {
    let selects = matches!(skeleton, "cheetah-24" | "cheetah24");
    if selects
        && !CHEETAH_ANIMALS
            .iter()
            .any(|a| a.eq_ignore_ascii_case(animal))
    {
        return Err(format!(
            "unknown animal `{animal}` for skeleton {skeleton}: known animals are {} (`acinoset` is the \
             parameter set of the other AcinoSet animals)",
            CHEETAH_ANIMALS.join(", ")
        ));
    }
    Ok(())
}

/// A skeleton by name: a built-in ([`BUILTIN_NAMES`], with [`check_animal`]) or a skeleton file.
pub fn skeleton_named(
    name: &str,
    animal: Option<&str>,
) -> Result<crate::Skeleton, crate::SkeletonError> {
    if BUILTIN_NAMES.contains(&name) || name == "cheetah24" {
        if let Some(a) = animal {
            check_animal(name, a).map_err(|message| crate::SkeletonError::Invalid {
                context: name.to_string(),
                field: "animal".into(),
                message,
            })?;
        }
        if let Some(s) = builtin(name, animal) {
            return Ok(s);
        }
    }
    let p = std::path::Path::new(name);
    if p.is_file() {
        return crate::Skeleton::from_file(p);
    }
    Err(crate::SkeletonError::Invalid {
        context: name.to_string(),
        field: "skeleton".into(),
        message: format!(
            "unknown skeleton: expected one of {} or a .toml/.json skeleton file",
            BUILTIN_NAMES.join(", ")
        ),
    })
}
