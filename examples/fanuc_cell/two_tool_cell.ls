/PROG  TWO_TOOL_CELL
/ATTR
OWNER		= MNEDITOR;
COMMENT		= "kincal two-tool cell";
PROG_SIZE	= 1500;
CREATE		= DATE 26-12-22  TIME 10:00:00;
MODIFIED	= DATE 26-12-22  TIME 10:00:00;
FILE_NAME	= ;
VERSION		= 0;
LINE_COUNT	= 13;
MEMORY_SIZE	= 1800;
PROTECT		= READ_WRITE;
TCD:  STACK_SIZE	= 0,
      TASK_PRIORITY	= 50,
      TIME_SLICE	= 0,
      BUSY_LAMP_OFF	= 0,
      ABORT_REQUEST	= 0,
      PAUSE_REQUEST	= 0;
DEFAULT_GROUP	= 1,*,*,*,*;
CONTROL_CODE	= 00000000 00000000;
/MN
   1:  UFRAME_NUM=1 ;
   2:  UTOOL_NUM=1 ;
   3:J P[1] 100% FINE    ;
   4:L P[2] 500mm/sec CNT50    ;
   5:L P[3] 500mm/sec FINE    ;
   6:  UFRAME_NUM=2 ;
   7:  UTOOL_NUM=2 ;
   8:J P[4] 100% FINE    ;
   9:L P[5] 200mm/sec FINE    ;
  10:  UFRAME_NUM=0 ;
  11:L P[6] 500mm/sec FINE    ;
/POS
P[1]{
   GP1:
	UF : 1, UT : 1,		CONFIG : 'N U T, 0, 0, 0',
	X =   173.419  mm,	Y =  -402.556  mm,	Z =  1059.648  mm,
	W =   152.627 deg,	P =   -35.629 deg,	R =   -13.962 deg
};
P[2]{
   GP1:
	UF : 1, UT : 1,		CONFIG : 'N U T, 0, 0, 0',
	X =   437.622  mm,	Y =  -275.952  mm,	Z =   282.479  mm,
	W =  -174.727 deg,	P =    -9.282 deg,	R =   -59.238 deg
};
P[3]{
   GP1:
	UF : 1, UT : 1,		CONFIG : 'N U T, 0, 0, 0',
	X =   657.556  mm,	Y =  -341.526  mm,	Z =  1306.542  mm,
	W =   158.479 deg,	P =   -38.574 deg,	R =   -16.708 deg
};
P[4]{
   GP1:
	UF : 2, UT : 2,		CONFIG : 'N U T, 0, 0, 0',
	X =  -463.550  mm,	Y =   655.827  mm,	Z =   684.236  mm,
	W =   158.821 deg,	P =    -4.164 deg,	R =   146.734 deg
};
P[5]{
   GP1:
	UF : 2, UT : 2,		CONFIG : 'N U T, 0, 0, 0',
	X =  -340.083  mm,	Y =   968.890  mm,	Z =  1130.300  mm,
	W =  -167.065 deg,	P =   -22.069 deg,	R =   105.296 deg
};
P[6]{
   GP1:
	UF : 0, UT : 2,		CONFIG : 'N U T, 0, 0, 0',
	X =  2134.007  mm,	Y =    72.855  mm,	Z =   595.851  mm,
	W =   173.838 deg,	P =    10.661 deg,	R =   -10.748 deg
};
/END
