# expecys mustname: 8:1
,s]  :b1
