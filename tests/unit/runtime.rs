//! Unit tests of `src/runtime.rs`.

#[test]
fn purge_delay_option_is_the_one_we_think() {
    // Fails if a mimalloc upgrade moves the option: the default read back is no longer one of
    // its known values.
    assert!(neuromorph::runtime::keep_freed_pages());
    // SAFETY: as above.
    let v = unsafe { libmimalloc_sys::mi_option_get(neuromorph::runtime::MI_OPTION_PURGE_DELAY) };
    assert!(v == -1 || std::env::var_os("MIMALLOC_PURGE_DELAY").is_some());
}
