//! The per-pixel effects of a [`super::Sample`] on the renderer's buffers.
