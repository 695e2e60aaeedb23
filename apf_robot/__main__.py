from apf_robot.cli import main

raise SystemExit(main())
