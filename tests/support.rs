//! Helpers shared by the validation modules.
