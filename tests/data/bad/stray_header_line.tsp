NAME : stray_header_line
TYPE : TSP
DIMENSION : 4
this line is not a header field
EDGE_WEIGHT_TYPE : EUC_2D
NODE_COORD_SECTION
1 0 0
2 3 4
3 6 8
4 1 1
EOF
