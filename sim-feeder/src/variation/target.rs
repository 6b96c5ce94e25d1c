//! The target as it really is: the node's mesh with a [`super::Sample`]'s model errors.
