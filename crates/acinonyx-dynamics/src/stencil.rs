//! Finite-difference states of a frame for the EOM residual of a trajectory: q, q̇, q̈ of frame n from
//! the coordinates of three consecutive frames, and the chain rule that turns the residual's
//! derivatives with respect to (q, q̇, q̈) into derivatives with respect to those three parameter blocks.

use crate::eom::EomJacobian;

/// Which three frames give a frame's (q, q̇, q̈).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Stencil {
    /// The monocular paper's implicit-Euler collocation: q̇_n = (q_n − q_{n−1})·fps and
    /// q̈_n = (q̇_n − q̇_{n−1})·fps, from frames (n−2, n−1, n). First-order accurate; the EOM of frame n
    /// then holds at the end of the window.
    Backward,
    /// Central differences q̇_n = (q_{n+1} − q_{n−1})·fps/2, q̈_n = (q_{n+1} − 2q_n + q_{n−1})·fps², from
    /// frames (n−1, n, n+1). Second-order accurate and symmetric in time.
    #[default]
    Central,
}

impl Stencil {
    /// Weights of the three window frames in (q, q̇, q̈).
    pub fn weights(self, fps: f64) -> [[f64; 3]; 3] {
        let (h, h2) = (fps, fps * fps);
        match self {
            Stencil::Backward => [[0.0, 0.0, 1.0], [0.0, -h, h], [h2, -2.0 * h2, h2]],
            Stencil::Central => [
                [0.0, 1.0, 0.0],
                [-0.5 * h, 0.0, 0.5 * h],
                [h2, -2.0 * h2, h2],
            ],
        }
    }

    /// (q, q̇, q̈) of the frame from the window's coordinates (oldest first).
    pub fn states(self, window: [&[f64]; 3], fps: f64) -> [Vec<f64>; 3] {
        let w = self.weights(fps);
        w.map(|c| {
            (0..window[0].len())
                .map(|i| c[0] * window[0][i] + c[1] * window[1][i] + c[2] * window[2][i])
                .collect()
        })
    }

    /// ∂r/∂(window frame k), k = 0, 1, 2 (oldest first), each P × P row-major, from the residual's
    /// derivatives with respect to (q, q̇, q̈).
    pub fn window_jacobians(self, j: &EomJacobian, fps: f64) -> [Vec<f64>; 3] {
        let w = self.weights(fps);
        std::array::from_fn(|k| {
            (0..j.d_q.len())
                .map(|e| w[0][k] * j.d_q[e] + w[1][k] * j.d_dq[e] + w[2][k] * j.d_ddq[e])
                .collect()
        })
    }
}
