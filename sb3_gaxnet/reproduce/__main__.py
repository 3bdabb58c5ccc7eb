import sys

from sb3_gaxnet.reproduce.cli import main

main(sys.argv[1:])
