from teachbot.cli import main

main()
