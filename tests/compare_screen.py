#!/usr/bin/env python3
"""Compares a screen grab (xwd -root, the X Window Dump format) with a PNG rendered headless.

Usage: compare_screen.py GRAB.xwd REFERENCE.png MIN_MATCHING_FRACTION
Prints the grab's size and, of the pixels lit in either image, the fraction whose channels all lie
within 48 levels of the reference's; exits 1 when the sizes differ, the screen is dark, or fewer
pixels match than asked. Reads both formats
itself (the standard library only), so the check needs no image tool on the machine.
"""
import struct
import sys
import zlib


def read_xwd(path):
    data = open(path, "rb").read()
    h = struct.unpack(">25I", data[:100])
    header_size, version, fmt, depth, width, height = h[0], h[1], h[2], h[3], h[4], h[5]
    byte_order, bpp, bytes_per_line = h[7], h[11], h[12]
    masks, ncolors = h[14:17], h[19]
    if version != 7 or fmt != 2 or bpp != 32:
        raise SystemExit(f"{path}: expected a 32-bit ZPixmap XWD (version 7), got version {version}, "
                         f"format {fmt}, {bpp} bits per pixel")
    offset = header_size + 12 * ncolors
    shifts = [(m & -m).bit_length() - 1 for m in masks]
    endian = "<" if byte_order == 0 else ">"
    rows = []
    for y in range(height):
        line = data[offset + y * bytes_per_line: offset + y * bytes_per_line + 4 * width]
        px = struct.unpack(endian + f"{width}I", line)
        rows.append([tuple((p & m) >> s for m, s in zip(masks, shifts)) for p in px])
    return width, height, rows


def read_png(path):
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", f"{path}: not a PNG"
    pos, idat = 8, b""
    while pos < len(data):
        length, kind = struct.unpack(">I4s", data[pos:pos + 8])
        body = data[pos + 8:pos + 8 + length]
        if kind == b"IHDR":
            width, height, bit_depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", body)
            if bit_depth != 8 or colour not in (2, 6) or interlace:
                raise SystemExit(f"{path}: expected 8-bit RGB(A), not interlaced")
            channels = 3 if colour == 2 else 4
        elif kind == b"IDAT":
            idat += body
        pos += 12 + length
    raw = zlib.decompress(idat)
    stride = width * channels
    rows, prev = [], bytearray(stride)
    for y in range(height):
        f = raw[y * (stride + 1)]
        cur = bytearray(raw[y * (stride + 1) + 1:(y + 1) * (stride + 1)])
        for i in range(stride):
            a = cur[i - channels] if i >= channels else 0
            b = prev[i]
            c = prev[i - channels] if i >= channels else 0
            if f == 1:
                cur[i] = (cur[i] + a) & 255
            elif f == 2:
                cur[i] = (cur[i] + b) & 255
            elif f == 3:
                cur[i] = (cur[i] + (a + b) // 2) & 255
            elif f == 4:
                p = a + b - c
                pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
                cur[i] = (cur[i] + (a if pa <= pb and pa <= pc else b if pb <= pc else c)) & 255
        rows.append([tuple(cur[x * channels:x * channels + 3]) for x in range(width)])
        prev = cur
    return width, height, rows


def main():
    grab, ref, need = sys.argv[1], sys.argv[2], float(sys.argv[3])
    gw, gh, g = read_xwd(grab)
    rw, rh, r = read_png(ref)
    print(f"screen {gw}x{gh}, reference {rw}x{rh}")
    if (gw, gh) != (rw, rh):
        print("FAIL: the screen is not the projector's size")
        return 1
    # Most of a projector image is black (no light): count the pixels lit in either image.
    match = lit = lit_screen = lit_ref = 0
    for y in range(gh):
        for gp, rp in zip(g[y], r[y]):
            on_screen, on_ref = max(gp) > 40, max(rp) > 40
            lit_screen += on_screen
            lit_ref += on_ref
            if on_screen or on_ref:
                lit += 1
                match += all(abs(a - b) <= 48 for a, b in zip(gp, rp))
    fraction = match / max(lit, 1)
    print(f"lit pixels: {lit_screen} on the screen, {lit_ref} in the headless render; of those lit in either, "
          f"{100 * fraction:.2f} % match")
    if lit_screen < 0.5 * lit_ref:
        print("FAIL: the screen is (nearly) dark")
        return 1
    if fraction < need:
        print(f"FAIL: below {100 * need:.1f} %")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
