#!/usr/bin/env python3
"""Turns a `tmux capture-pane -e -p` dump (ANSI colours) into a self-contained HTML page, so a
headless browser can take a screenshot of the terminal UI for the README."""
import html
import re
import sys

BASIC = ["#000000", "#cd3131", "#0dbc79", "#e5e510", "#2472c8", "#bc3fbc", "#11a8cd", "#e5e5e5"]
BRIGHT = ["#666666", "#f14c4c", "#23d18b", "#f5f543", "#3b8eea", "#d670d6", "#29b8db", "#ffffff"]


def xterm256(n):
    if n < 8:
        return BASIC[n]
    if n < 16:
        return BRIGHT[n - 8]
    if n < 232:
        n -= 16
        steps = [0, 95, 135, 175, 215, 255]
        return "#%02x%02x%02x" % (steps[n // 36], steps[(n // 6) % 6], steps[n % 6])
    v = 8 + 10 * (n - 232)
    return "#%02x%02x%02x" % (v, v, v)


def convert(text):
    fg, bg, bold = None, None, False
    out = []
    for part in re.split(r"(\x1b\[[0-9;]*m)", text):
        m = re.fullmatch(r"\x1b\[([0-9;]*)m", part)
        if not m:
            if part:
                style = []
                if fg:
                    style.append("color:" + fg)
                if bg:
                    style.append("background:" + bg)
                if bold:
                    style.append("font-weight:bold")
                # One fixed-width cell a character: braille and box glyphs may come from a
                # fallback font of another width.
                cells = "".join("<i>%s</i>" % html.escape(ch) if ch != "\n" else "\n" for ch in part)
                out.append('<span style="%s">%s</span>' % (";".join(style), cells))
            continue
        codes = [int(c) if c else 0 for c in m.group(1).split(";")]
        i = 0
        while i < len(codes):
            c = codes[i]
            if c == 0:
                fg, bg, bold = None, None, False
            elif c == 1:
                bold = True
            elif c == 22:
                bold = False
            elif 30 <= c <= 37:
                fg = BASIC[c - 30]
            elif 90 <= c <= 97:
                fg = BRIGHT[c - 90]
            elif 40 <= c <= 47:
                bg = BASIC[c - 40]
            elif 100 <= c <= 107:
                bg = BRIGHT[c - 100]
            elif c == 39:
                fg = None
            elif c == 49:
                bg = None
            elif c in (38, 48) and i + 1 < len(codes):
                if codes[i + 1] == 5 and i + 2 < len(codes):
                    col = xterm256(codes[i + 2])
                    i += 2
                elif codes[i + 1] == 2 and i + 4 < len(codes):
                    col = "#%02x%02x%02x" % tuple(codes[i + 2:i + 5])
                    i += 4
                else:
                    col = None
                if c == 38:
                    fg = col
                else:
                    bg = col
            i += 1
    return "".join(out)


body = convert(sys.stdin.read())
print(
    "<!doctype html><html><head><meta charset='utf-8'><style>"
    "body{margin:0;background:#1e1e1e;color:#d4d4d4}"
    "pre{margin:8px;font-family:'DejaVu Sans Mono',monospace;font-size:13px;line-height:16px}"
    "i{font-style:normal;display:inline-block;width:8px;height:16px;overflow:hidden;vertical-align:top}"
    "</style></head><body><pre>" + body + "</pre></body></html>"
)
