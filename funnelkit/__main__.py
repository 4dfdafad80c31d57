from funnelkit.cli import main

main()
