/* A test-only stand-in for Windows' bcryptprimitives.dll, which Wine 8 lacks: the Rust standard
 * library in the packaged DLL imports its ProcessPrng (Windows 10 and later have it). Built by
 * zig next to the Windows closed-loop master for the Wine run only, never shipped. It fills the
 * buffer from RtlGenRandom (advapi32's SystemFunction036), which Wine has. */
#include <windows.h>

BOOLEAN WINAPI SystemFunction036(PVOID buffer, ULONG length);

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T size) {
    while (size > 0) {
        ULONG chunk = size > 0x7fffffff ? 0x7fffffff : (ULONG)size;
        if (!SystemFunction036(data, chunk)) {
            return FALSE;
        }
        data += chunk;
        size -= chunk;
    }
    return TRUE;
}
