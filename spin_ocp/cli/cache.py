"""``spin-ocp cache list [--json]`` and ``spin-ocp cache clear``: the compiled-code cache."""

from __future__ import annotations


def add_parser(subparsers):
    """Register the ``cache`` command group."""
    p = subparsers.add_parser("cache", help="list or clear the cache of compiled NLP and model code")
    sub = p.add_subparsers(dest="cache_command", required=True)
    ls = sub.add_parser("list", help="cache folder and its entries (name, size, compile time, validity)")
    ls.add_argument("--json", action="store_true", help="print the entries' records as JSON")
    ls.set_defaults(func=cmd_list)
    cl = sub.add_parser("clear", help="remove every entry (the next run compiles again)")
    cl.set_defaults(func=cmd_clear)
    return p


def cmd_list(args):
    import json

    from ..compile_cache import cache_dir, list_entries

    entries = list_entries()
    if args.json:
        print(json.dumps({"cache_dir": str(cache_dir()), "entries": entries}, indent=2))
        return 0
    print(f"cache folder: {cache_dir()} ({len(entries)} entr{'y' if len(entries) == 1 else 'ies'}; "
          "set SPIN_OCP_CACHE to move it)")
    for e in entries:
        state = "ok" if e["valid"] else f"INVALID: {e['problem']} (rebuilt on next use)"
        print(f"  {e.get('key', '?')[:12]}  {e.get('name', '?'):22s} {e['library_bytes'] / 1e6:7.1f} MB  "
              f"compiled in {e.get('compile_time_s', float('nan')):6.1f} s  {e.get('created_utc', '?')}  "
              f"{' '.join(e.get('flags', []))}  {state}")
    return 0


def cmd_clear(args):
    from ..compile_cache import cache_dir, clear

    n = clear()
    print(f"removed {n} entr{'y' if n == 1 else 'ies'} from {cache_dir()}")
    return 0
