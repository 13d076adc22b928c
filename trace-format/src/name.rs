//! The one rule that turns a scenario name into the name of its constants.

/// The name of a scenario's constants in generated Rust and C: `finite-horizon` ->
/// `FINITE_HORIZON`.
///
/// The rule, character by character (Unicode scalar values, not bytes):
///
/// 1. an ASCII letter becomes upper case and an ASCII digit stays;
/// 2. anything else (`-`, `.`, `_`, a space, any non-ASCII character such as `é`)
///    becomes one `_`;
/// 3. if the result does not start with an ASCII letter (the name is empty, or starts
///    with a digit or with a character rule 2 replaced), `S_` is put in front.
///
/// So the result is never empty, is made of `A`–`Z`, `0`–`9` and `_` only, and starts
/// with a letter: a valid Rust identifier and a valid C identifier that is not one
/// of C's reserved names (those starting with `_` and a capital or a second `_`), nor
/// a keyword of either language (they are lower case or start with `_`). It is the
/// name of the Rust constant in `mpc_core::tuned` and, after `OCD_`, of the C array in
/// `include/ocd_weights.h`.
///
/// Different names can map to the same constant (`a-b` and `a.b` both give `A_B`);
/// the baker refuses two results of the same scenario, not two scenarios whose names
/// collide here.
///
/// ```
/// use trace_format::const_name;
/// assert_eq!(const_name("finite-horizon"), "FINITE_HORIZON");
/// assert_eq!(const_name("local.opt-2"), "LOCAL_OPT_2");
/// assert_eq!(const_name("4lanes"), "S_4LANES");
/// assert_eq!(const_name("-x"), "S__X");
/// assert_eq!(const_name("café"), "CAF_");
/// assert_eq!(const_name(""), "S_");
/// ```
pub fn const_name(name: &str) -> String {
    let mapped: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() {
                c.to_ascii_uppercase()
            } else {
                '_'
            }
        })
        .collect();
    if mapped.starts_with(|c: char| c.is_ascii_alphabetic()) {
        mapped
    } else {
        format!("S_{mapped}")
    }
}
