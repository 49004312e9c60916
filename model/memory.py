"""Handing freed memory back to the kernel."""
import ctypes
import gc


def release_memory() -> None:
    """Free what was dropped and hand the heap's free pages back to the kernel: the features are
    many arrays of 10 to 20 KB, below glibc's mmap threshold, so freeing them alone would leave
    the pages with this process."""
    gc.collect()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: the memory is free for this process only
        pass
