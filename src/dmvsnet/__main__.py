import sys

from dmvsnet.cli.main import main

sys.exit(main())
