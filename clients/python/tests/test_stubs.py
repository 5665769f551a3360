"""The committed gRPC stubs must match what proto/ generates today."""
import importlib.util
import pathlib

HERE = pathlib.Path(__file__).resolve().parent
PKG = HERE.parent


def test_stubs_are_not_stale(tmp_path):
    spec = importlib.util.spec_from_file_location("generate_stubs", PKG / "scripts" / "generate_stubs.py")
    gen = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(gen)
    gen.generate(tmp_path)
    committed = PKG / "ferrogym" / "_proto"
    for f in sorted(tmp_path.iterdir()):
        assert (committed / f.name).read_text() == f.read_text(), (
            f"{f.name} is stale: run python clients/python/scripts/generate_stubs.py"
        )
