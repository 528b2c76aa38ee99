//! The stock-portfolio allocation game of SPEC.md section 3.
