//! Variable table generated from modelDescription.xml (lands with issue 2).
