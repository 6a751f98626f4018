from physinv.cli import run

run()
