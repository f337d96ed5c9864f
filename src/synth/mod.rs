//! The synthetic talking-face corpus generator (issue 4). Being written.
