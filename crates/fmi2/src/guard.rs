//! What every `extern "C"` function of this crate needs at the boundary: a panic guard and
//! NUL-safe strings in both directions. One copy, used by the C ABI and the FMU alike.

use std::ffi::{c_char, CStr, CString};
use std::panic::{catch_unwind, AssertUnwindSafe};

/// Runs `f`, turning a panic into its message: nothing unwinds across the C boundary.
pub fn catch<R>(f: impl FnOnce() -> R) -> Result<R, String> {
    catch_unwind(AssertUnwindSafe(f)).map_err(|p| {
        if let Some(s) = p.downcast_ref::<&str>() {
            s.to_string()
        } else if let Some(s) = p.downcast_ref::<String>() {
            s.clone()
        } else {
            "unknown panic".into()
        }
    })
}

/// A message as a C string (interior NULs become spaces, so nothing is cut or lost).
pub fn c_message(s: &str) -> CString {
    CString::new(s.replace('\0', " ")).unwrap_or_default()
}

/// Copies `msg` into a caller buffer (truncated, always NUL-terminated when cap > 0).
///
/// # Safety
/// `buf` is NULL or has `cap` writable bytes.
pub unsafe fn write_cstr(buf: *mut c_char, cap: usize, msg: &str) {
    if buf.is_null() || cap == 0 {
        return;
    }
    let bytes = msg.as_bytes();
    let n = bytes.len().min(cap - 1);
    std::ptr::copy_nonoverlapping(bytes.as_ptr() as *const c_char, buf, n);
    *buf.add(n) = 0;
}

/// Why a C string argument was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StrError {
    /// The pointer is NULL.
    Null,
    /// The bytes are not UTF-8.
    NotUtf8,
}

/// A NUL-terminated UTF-8 argument.
///
/// # Safety
/// `p` is NULL or points to a NUL-terminated string that outlives `'a`.
pub unsafe fn str_arg<'a>(p: *const c_char) -> Result<&'a str, StrError> {
    if p.is_null() {
        return Err(StrError::Null);
    }
    CStr::from_ptr(p).to_str().map_err(|_| StrError::NotUtf8)
}

/// A NUL-terminated argument read leniently (invalid UTF-8 replaced), for names and URIs
/// that are only echoed back or compared; None when NULL.
///
/// # Safety
/// As [`str_arg`].
pub unsafe fn lossy_arg(p: *const c_char) -> Option<String> {
    if p.is_null() {
        None
    } else {
        Some(CStr::from_ptr(p).to_string_lossy().into_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_panic_becomes_its_message() {
        assert_eq!(catch(|| 3), Ok(3));
        assert_eq!(
            catch(|| -> i32 { panic!("boom {}", 7) }),
            Err("boom 7".into())
        );
    }

    #[test]
    fn interior_nuls_do_not_cut_a_message() {
        assert_eq!(c_message("a\0b").to_str().unwrap(), "a b");
    }

    #[test]
    fn buffers_are_truncated_and_terminated() {
        let mut buf = [1 as c_char; 4];
        unsafe { write_cstr(buf.as_mut_ptr(), buf.len(), "hello") };
        assert_eq!(
            unsafe { CStr::from_ptr(buf.as_ptr()) }.to_str().unwrap(),
            "hel"
        );
    }

    #[test]
    fn string_arguments_are_checked() {
        assert_eq!(unsafe { str_arg(std::ptr::null()) }, Err(StrError::Null));
        let bad = [0xffu8 as c_char, 0];
        assert_eq!(unsafe { str_arg(bad.as_ptr()) }, Err(StrError::NotUtf8));
        let ok = c"fine";
        assert_eq!(unsafe { str_arg(ok.as_ptr()) }, Ok("fine"));
    }
}
