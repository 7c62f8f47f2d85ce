//! The command line's own parts (not in the library): the benchmark harness, which also
//! starts Python and Mitsuba 3.

pub mod bench;
