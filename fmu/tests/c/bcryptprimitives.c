/* ProcessPrng, for running the Windows DLLs under Wine 8 (Debian 12's),
 * which lacks bcryptprimitives.dll: Rust's standard library on Windows
 * imports ProcessPrng from it (Windows 10 and later ship it). fmu/test.sh
 * builds this stand-in with mingw-w64 next to the test master only; the
 * FMUs do not carry it, and on Windows the system's own is used. */
#include <windows.h>
#include <ntsecapi.h>

__declspec(dllexport) BOOL WINAPI ProcessPrng(PBYTE data, SIZE_T len) {
    while (len > 0) {
        ULONG chunk = len > 0x10000000 ? 0x10000000 : (ULONG)len;
        if (!RtlGenRandom(data, chunk)) return FALSE;
        data += chunk;
        len -= chunk;
    }
    return TRUE;
}
