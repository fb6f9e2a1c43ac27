from pneubend_cli.cli import main

main()
