//! The LSTM state (h, c): a plain value owned by the pipeline, with explicit snapshot and
//! restore, so that a rejected frame never leaves its trace in the state.

/// h and c of the recurrent stage.
#[derive(Debug, Clone, PartialEq)]
pub struct LstmState {
    /// Hidden state.
    pub h: Vec<f32>,
    /// Cell state.
    pub c: Vec<f32>,
}

impl LstmState {
    /// A zero state of `len` elements each (ACQUIRING).
    pub fn zeros(len: usize) -> Self {
        Self {
            h: vec![0.0; len],
            c: vec![0.0; len],
        }
    }

    /// Zeroes the state in place.
    pub fn reset(&mut self) {
        self.h.fill(0.0);
        self.c.fill(0.0);
    }

    /// Copies `other` into `self` in place (no allocation).
    pub fn copy_from(&mut self, other: &LstmState) {
        self.h.copy_from_slice(&other.h);
        self.c.copy_from_slice(&other.c);
    }

    /// True when every element is zero.
    pub fn is_zero(&self) -> bool {
        self.h.iter().chain(&self.c).all(|v| *v == 0.0)
    }
}
